# Fine-tune a policy cloned from expert demonstrations (cabletow imitate) with PPO and a centralized
# critic: the critic also sees the global state, each robot's actor only its own observation.
# The actor stays frozen for the first 150k agent steps while the critic learns (train.critic_warmup).
# `cabletow train --config generalist_ctde --set train.init_from=PATH/TO/clone.zip`
name: generalist_ctde
env:
  scenario: open_field
  mix: [open_field, cluttered, diagonal_gap, random, narrow_gap]
  n_robots: 3
  load: ""               # each scenario's own (narrow_gap: heavy)
  overrides:
    reward: {time: 0.002, collision: 0.5}
randomize:
  load_mass: []
  mu_tan: [0.4, 0.6]
  cable_length: [0.95, 1.05]
ppo:
  policy: ctde
  learning_rate: 5.0e-5
  n_steps: 256
  batch_size: 1280
  n_epochs: 5
  gamma: 0.99
  clip_range: 0.1
  ent_coef: 0.0
train:
  total_timesteps: 3000000
  n_copies: 5
  n_processes: 1
  checkpoint_every: 150000
  eval_every: 150000
  eval_episodes: 2
  critic_warmup: 150000
