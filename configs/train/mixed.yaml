# One policy for open_field and cluttered: half the env copies run each scenario.
# Reward weights through the env's config as in cluttered_finetune.yaml.
# `cabletow train --config configs/train/mixed.yaml --set train.init_from=agents/checkpoints/generalist.zip`
name: mixed
env:
  scenario: cluttered
  mix: [open_field, cluttered]
  n_robots: 3
  load: nominal
  overrides:
    reward: {time: 0.002, collision: 0.2}
ppo:
  learning_rate: 2.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  ent_coef: 0.002
train:
  total_timesteps: 2400000
  n_copies: 4
  n_processes: 1
  checkpoint_every: 100000
  eval_every: 200000
  eval_episodes: 2
