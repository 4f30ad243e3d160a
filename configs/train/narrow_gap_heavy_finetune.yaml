# narrow_gap with the scenario's heavy (5 kg) load, fine-tuned from a narrow_gap nominal-load policy.
# `cabletow train --config configs/train/narrow_gap_heavy_finetune.yaml --set train.init_from=PATH.zip`
name: narrow_gap_heavy_finetune
env:
  scenario: narrow_gap
  n_robots: 3
  load: heavy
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
