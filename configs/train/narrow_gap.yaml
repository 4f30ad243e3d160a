# PPO, 3 robots, narrow_gap (2.2 m gap, narrower than the 3 m taut team; the scenario's heavy load).
# Curriculum: open field first (nominal load, until 90 % eval success or 600k steps), then narrow_gap.
# `cabletow train --config configs/train/narrow_gap.yaml`; steps are agent steps (env steps x 3).
name: narrow_gap
env:
  scenario: narrow_gap
  n_robots: 3
  load: ""          # each scenario's own preset: nominal on open_field, heavy on narrow_gap
curriculum:
  - {scenario: open_field, until_step: 600000, until_success: 0.9}
  - {scenario: narrow_gap}
ppo:
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
train:
  total_timesteps: 6000000
  n_copies: 4
  n_processes: 1
  checkpoint_every: 100000
  eval_every: 300000
  eval_episodes: 2
