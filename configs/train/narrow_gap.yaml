# PPO, 3 robots, narrow_gap (2.2 m gap, narrower than the 3 m taut team) with the heavy load
# (5 kg: one robot cannot move it, three can). Curriculum: tow the heavy load in the open field
# first (until 90 % eval success or 600k steps), then narrow_gap. Reward weights through the
# env's config: a small time cost against stalling, a lighter collision cost.
# `cabletow train --config configs/train/narrow_gap.yaml [--set train.init_from=agents/checkpoints/generalist.zip]`
name: narrow_gap
env:
  scenario: narrow_gap
  n_robots: 3
  load: heavy
  overrides:
    reward: {time: 0.002, collision: 0.2}
curriculum:
  - {scenario: open_field, until_step: 600000, until_success: 0.9}
  - {scenario: narrow_gap}
ppo:
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  ent_coef: 0.002
train:
  total_timesteps: 4000000
  n_copies: 4
  n_processes: 1
  checkpoint_every: 100000
  eval_every: 200000
  eval_episodes: 2
