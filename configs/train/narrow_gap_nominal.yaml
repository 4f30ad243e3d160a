# narrow_gap with the nominal (1 kg) load instead of the scenario's heavy one: the 2.2 m gap
# (narrower than the 3 m taut team) without the three-robots-must-pull constraint.
# Reward weights through the env's config as in cluttered_finetune.yaml.
# `cabletow train --config configs/train/narrow_gap_nominal.yaml --set train.init_from=agents/checkpoints/generalist.zip`
name: narrow_gap_nominal
env:
  scenario: narrow_gap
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
