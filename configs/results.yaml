# Every published result: one `cabletow` command line per job.
#   cabletow report run [JOB ...]   runs them (writes docs/results/<job>.json and the figures)
#   cabletow report tables          refills the README tables from the JSON
# Seeds 0-19 are evaluation seeds; the demonstrations the learned policies were cloned from use seeds >= 1000.
jobs:
  learned: >-
    eval --policy ppo:agents/checkpoints/generalist.zip --scenario open_field cluttered diagonal_gap narrow_gap random
    --n-robots 3 --episodes 20 --seed 0 --json docs/results/learned.json --plot docs/learned.png
  learned_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist.zip --scenario open_field cluttered --n-robots 1 2 4 6
    --episodes 20 --seed 0 --json docs/results/learned_team_size.json
  learned_ctde: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde.zip --scenario open_field cluttered diagonal_gap narrow_gap random
    --n-robots 3 --episodes 20 --seed 0 --json docs/results/learned_ctde.json
  learned_ctde_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde.zip --scenario open_field cluttered --n-robots 1 2 4 6
    --episodes 20 --seed 0 --json docs/results/learned_ctde_team_size.json
  learned_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --json docs/results/learned_scaling.json
  learned_ctde_shield: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_shield.zip --scenario open_field cluttered diagonal_gap narrow_gap random
    --n-robots 3 --episodes 20 --seed 0 --json docs/results/learned_ctde_shield.json
  learned_ctde_shield_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_shield.zip --scenario open_field cluttered --n-robots 1 2 4 6
    --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_shield_team_size.json
  learned_shield_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_shield.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --json docs/results/learned_shield_scaling.json
  learned_ctde_teams: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_teams.zip --scenario open_field cluttered diagonal_gap narrow_gap random
    --n-robots 3 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_teams.json
  learned_ctde_teams_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_teams.zip --scenario open_field cluttered --n-robots 1 2 4 6
    --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_teams_team_size.json
  learned_teams_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_teams.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --backend ray --json docs/results/learned_teams_scaling.json
  learned_ctde_contact: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_contact.zip --scenario open_field cluttered diagonal_gap narrow_gap random
    --n-robots 3 --episodes 20 --seed 0 --json docs/results/learned_ctde_contact.json
  learned_ctde_contact_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_contact.zip --scenario open_field cluttered --n-robots 1 2 4 6
    --episodes 20 --seed 0 --json docs/results/learned_ctde_contact_team_size.json
  learned_contact_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_contact.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --json docs/results/learned_contact_scaling.json
  learned_contact_shield: >-
    eval --policy shield:ppo:agents/checkpoints/generalist_ctde_contact.zip --scenario open_field cluttered diagonal_gap
    narrow_gap random --n-robots 3 --episodes 20 --seed 0 --backend ray --json docs/results/learned_contact_shield.json
  learned_ctde_contact_shield: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_contact_shield.zip --scenario open_field cluttered diagonal_gap
    narrow_gap random --n-robots 3 --episodes 20 --seed 0 --json docs/results/learned_ctde_contact_shield.json
  learned_ctde_contact_shield_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_contact_shield.zip --scenario open_field cluttered
    --n-robots 1 2 4 6 --episodes 20 --seed 0 --json docs/results/learned_ctde_contact_shield_team_size.json
  learned_contact_shield_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_contact_shield.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --json docs/results/learned_contact_shield_scaling.json
  learned_rllib: >-
    eval --policy rllib:agents/checkpoints/rllib_random rllib:agents/checkpoints/rllib_random_warm
    ppo:agents/checkpoints/generalist_ctde.zip rllib:agents/checkpoints/rllib_ctde_random
    ppo:agents/checkpoints/generalist_ctde_rotation.zip --scenario random
    --n-robots 3 --episodes 20 --seed 0 --json docs/results/learned_rllib.json
  clone_n3: >-
    eval --policy ppo:agents/checkpoints/clone_n3.zip --scenario open_field cluttered diagonal_gap narrow_gap random
    --n-robots 3 --episodes 20 --seed 0 --json docs/results/clone_n3.json
  curve: >-
    curve --point bc:BC:20730:docs/results/learned.json --ppo-eval docs/results/generalist_ctde_train_eval.jsonl
    --ppo-offset 20730 --ppo-eval docs/results/generalist_ctde_stage2_train_eval.jsonl --ppo-offset 271610
    --n-robots 3 --point ppo:generalist_ctde:346610:docs/results/learned_ctde.json
    --point ppo:contact:2149418:docs/results/learned_ctde_contact.json
    --point ppo:contact_shield:2751530:docs/results/learned_ctde_contact_shield.json
    --point ppo:brake:3464130:docs/results/learned_ctde_brake.json
    --point ppo:rotation:3539138:docs/results/learned_ctde_rotation.json
    --point ppo:horizon:3694786:docs/results/learned_ctde_horizon.json
    --point ppo:sizes:4219074:docs/results/learned_ctde_sizes.json
    --point ppo:detour:4647874:docs/results/learned_ctde_detour.json --expert 1.0
    --out docs/learning_curve.png
  expert: >-
    eval --policy expert --scenario open_field cluttered diagonal_gap narrow_gap random --n-robots 3
    --episodes 3 --seed 0 --backend ray --task-cpus expert=1 --json docs/results/expert.json
  expert_narrow: >-
    eval --policy expert --scenario narrow_gap --n-robots 3 --episodes 20 --seed 0 --backend ray --task-cpus expert=1
    --json docs/results/expert_narrow.json
  expert_gaps: >-
    eval --policy expert --scenario diagonal_gap cluttered --n-robots 3 --episodes 20 --seed 0 --backend ray
    --task-cpus expert=1 --json docs/results/expert_gaps.json
  expert_random: >-
    eval --policy expert --scenario random --n-robots 3 --episodes 20 --seed 0 --backend ray --task-cpus expert=1
    --json docs/results/expert_random.json
  expert_scaling: >-
    eval --policy expert --scenario scaling_gap --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 3 --seed 0
    --backend ray --task-cpus expert=1 --json docs/results/expert_scaling.json
  baselines: >-
    eval --policy random scripted --scenario open_field cluttered diagonal_gap narrow_gap random --n-robots 3
    --episodes 20 --seed 0 --json docs/results/baselines.json
  bench_act: >-
    bench act --policy ppo:agents/checkpoints/generalist.zip expert --n 1 3 6 12 --scenario cluttered
    --steps 200 --expert-steps 30 --json docs/results/bench_act.json
  learned_ctde_brake: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_brake.zip --scenario open_field cluttered diagonal_gap
    narrow_gap random --n-robots 3 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_brake.json
  learned_ctde_brake_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_brake.zip --scenario open_field cluttered
    --n-robots 1 2 4 6 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_brake_team_size.json
  learned_brake_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_brake.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --backend ray --json docs/results/learned_brake_scaling.json
  learned_ctde_rotation: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_rotation.zip --scenario open_field cluttered diagonal_gap
    narrow_gap random --n-robots 3 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_rotation.json
  learned_ctde_rotation_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_rotation.zip --scenario open_field cluttered
    --n-robots 1 2 4 6 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_rotation_team_size.json
  learned_rotation_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_rotation.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --backend ray --json docs/results/learned_rotation_scaling.json
  learned_ctde_horizon: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_horizon.zip --scenario open_field cluttered diagonal_gap
    narrow_gap random --n-robots 3 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_horizon.json
  learned_ctde_horizon_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_horizon.zip --scenario open_field cluttered
    --n-robots 1 2 4 6 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_horizon_team_size.json
  learned_horizon_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_horizon.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --backend ray --json docs/results/learned_horizon_scaling.json
  learned_ctde_sizes: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_sizes.zip --scenario open_field cluttered diagonal_gap
    narrow_gap random --n-robots 3 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_sizes.json
  learned_ctde_sizes_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_sizes.zip --scenario open_field cluttered
    --n-robots 1 2 4 6 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_sizes_team_size.json
  learned_sizes_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_sizes.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --backend ray --json docs/results/learned_sizes_scaling.json
  learned_ctde_sizes_one: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_sizes_one.zip --scenario open_field cluttered diagonal_gap
    narrow_gap random --n-robots 3 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_sizes_one.json
  learned_ctde_sizes_one_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_sizes_one.zip --scenario open_field cluttered
    --n-robots 1 2 4 6 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_sizes_one_team_size.json
  learned_sizes_one_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_sizes_one.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --backend ray --json docs/results/learned_sizes_one_scaling.json
  learned_ctde_detour: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_detour.zip --scenario open_field cluttered diagonal_gap
    narrow_gap random --n-robots 3 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_detour.json
  learned_ctde_detour_team_size: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_detour.zip --scenario open_field cluttered
    --n-robots 1 2 4 6 --episodes 20 --seed 0 --backend ray --json docs/results/learned_ctde_detour_team_size.json
  learned_detour_scaling: >-
    eval --policy ppo:agents/checkpoints/generalist_ctde_detour.zip --scenario scaling_gap
    --n-robots 1 2 3 4 5 6 7 8 9 10 11 12 --episodes 5 --seed 0 --backend ray --json docs/results/learned_detour_scaling.json
  bench_act_shield: >-
    bench act --policy ppo:agents/checkpoints/generalist_ctde_sizes.zip ppo:agents/checkpoints/generalist_ctde_sizes_one.zip ppo:agents/checkpoints/generalist_ctde_horizon.zip ppo:agents/checkpoints/generalist_ctde_rotation.zip ppo:agents/checkpoints/generalist_ctde_brake.zip
    ppo:agents/checkpoints/generalist_ctde_contact_shield.zip ppo:agents/checkpoints/generalist_ctde_contact.zip
    --n 1 3 6 12 --scenario cluttered --steps 200 --rounds 3 --json docs/results/bench_act_shield.json
  bench_act_detour: >-
    bench act --policy ppo:agents/checkpoints/generalist_ctde_detour.zip ppo:agents/checkpoints/generalist_ctde_sizes.zip
    --n 1 3 6 12 --scenario cluttered --steps 200 --rounds 5 --json docs/results/bench_act_detour.json
  bench_env: bench env --json docs/results/bench_env.json
  bench_env_batched: >-
    bench env --batch 1 8 32 128 --n 3 --lidar both --steps 2000 --rounds 5 --json docs/results/bench_env_batched.json
  bench_train: bench train --steps 12000 --processes 1 --batched 16 32 --json docs/results/bench_train.json
  bench_train_rllib: >-
    bench train --steps 12000 --processes 1 --batched 32 --rllib 0 1 2 --json docs/results/bench_train_rllib.json
  bench_train_ctde: >-
    bench train --policy ctde --steps 12000 --processes 1 --copies 5 --batched 5 32 --torch-threads 1 2 --json docs/results/bench_train_ctde.json
  bench_planner_targets: >-
    bench planner --n 3 6 12 --variants parallel --json docs/results/bench_planner_targets.json
  bench_planner: bench planner --json docs/results/bench_planner.json --plot docs/planner_times.png
