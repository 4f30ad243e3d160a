# The expert (the paper's cascaded planner): ExpertPolicy(config=None | path | dict, **overrides).
# Unknown keys raise ValueError naming the key and the allowed ones.
perception: ground_truth     # ground_truth | lidar
replan_period: 1.0           # s of sim time between centralized replans (Algorithm 1)
local_goal_distance: 2.0     # m ahead of the load on the global path (paper Fig. 8: 2 m)
extend_goal: true            # near the end the local goal stays local_goal_distance away, through the final goal (see ExpertPolicy._local_goal)
goal_stop_fraction: 0.5      # stop commanding once the load is within this fraction of the goal tolerance
stall_planned: 0.1           # m: a replan period in which the last plan moved the load at least this far (0 = off) ...
stall_ratio: 0.3             # ... and the load moved less than this fraction of it is a stall (see ExpertPolicy._stalled)
stall_standstill_s: 5.0      # s: the load moving less than stall_planned over this long is a stall too, whatever the plans said (0 = off)
escape_modes: true           # after a stall, do not solve the stalled modes again while the stall lasts (counted as escapes)
escape_exact_replans: 5      # after a stall, plan this many replans with the exact stick/slip model (friction: coulomb); 0 = off (configs/expert_no_exact_escape.yaml)
escape_exact_when: creep     # creep: only a stall whose plan's own cable pull stayed below friction; stall: every stall
obstacle_radius: 6.0         # m: obstacles farther than this from the load are not passed to the centralized planner
heading_speed_min: 0.1       # m/s: below this planned speed a robot keeps its heading; above it, it faces along its motion, forwards or backwards
global_planner:              # baselines.global_planner.GlobalPlanner
  resolution: 0.1
  theta_bins: 16
  margin: 0.3
  margin_cost: 4.0
  theta_weight: 0.3
  replan_distance: 1.0
  prune: true
centralized: {}              # baselines.central_config.CentralizedConfig fields (validated there)
decentralized: {}            # baselines.decentralized.DecentralizedConfig fields; their defaults are there (one source)
lidar:                        # baselines.perception.Perception (used when perception: lidar)
  obstacle_rate_hz: 5.0
  cluster_tolerance: 0.3
  min_cluster_points: 3
  box_padding: 0.05
  voxel: 0.05
  self_margin: 0.1
  wall_margin: 0.15
  load_noise_xy: 0.05
  load_noise_theta: 0.05
  kf_accel_std: 1.0
  kf_alpha_std: 2.0
