# Cluttered with path-progress shaping: the env's straight-line progress term is switched off
# (reward.progress = 0) and replaced, during training only, by progress along the A* load path
# (shaping.path_progress), so going around an obstacle the way the path does is not penalized.
# A small time cost makes stalling costly. Usually started from an open_field/cluttered policy:
# `cabletow train --config configs/train/cluttered_shaped.yaml --set train.init_from=PATH.zip`
name: cluttered_shaped
env:
  scenario: cluttered
  n_robots: 3
  load: nominal
  overrides:
    reward: {progress: 0.0, time: 0.002, collision: 0.2}
shaping:
  path_progress: 1.0
ppo:
  learning_rate: 2.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  ent_coef: 0.002
train:
  total_timesteps: 3000000
  n_copies: 4
  n_processes: 1
  checkpoint_every: 100000
  eval_every: 200000
  eval_episodes: 2
