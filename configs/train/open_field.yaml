# PPO, 3 robots, open field (load 6 m to the goal), nominal load.
# `cabletow train --config configs/train/open_field.yaml`; steps are agent steps (env steps x 3).
name: open_field
env:
  scenario: open_field
  n_robots: 3
  load: nominal
ppo:
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
train:
  total_timesteps: 3000000
  n_copies: 4
  n_processes: 1
  checkpoint_every: 100000
  eval_every: 300000
  eval_episodes: 3
