# Fine-tune a cluttered policy with reward weights that make stalling costly (the env's reward config):
# a small per-step time cost, a lighter collision cost, and some entropy to keep exploring.
# `cabletow train --config configs/train/cluttered_finetune.yaml --set train.init_from=PATH.zip`
name: cluttered_finetune
env:
  scenario: cluttered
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
  total_timesteps: 3000000
  n_copies: 4
  n_processes: 1
  checkpoint_every: 100000
  eval_every: 200000
  eval_episodes: 1
