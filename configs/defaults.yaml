# Default environment settings. Every key here can be overridden through the
# env's keyword arguments (e.g. parallel_env(physics={"cable": {"length": 1.2}}))
# or a scenario file's `overrides:` section. Unknown keys are rejected.
physics:
  # The physical model (see cabletow_env/params.py for the arithmetic behind
  # these numbers and the premise tests that check them).
  load:            # the towed box; mass comes from the load preset below
    width: 0.5       # m
    height: 0.5      # m
    mu_tan: 0.5      # tangential Coulomb friction coefficient
    mu_tor: 0.1      # m; torsional friction torque = mu_tor * m * g
  load_presets:
    nominal: {mass: 1.0}   # kg: one robot moves it, slowly
    heavy: {mass: 5.0}     # kg: one robot cannot move it, two can (slowly), three can
  robot:
    mass: 12.0         # kg (A1)
    length: 0.5        # m
    width: 0.3         # m
    f_stall: 14.0      # N, traction at standstill
    v_free: 1.2        # m/s, traction envelope F(v) = f_stall * max(f_min_fraction, 1 - |v|/v_free)
    f_min_fraction: 0.2
    tau_max: 5.0       # N m, yaw torque limit
    v_sagittal_max: 1.0  # m/s at action[0] = +-1
    v_lateral_max: 0.5   # m/s at action[1] = +-1
    yaw_rate_max: 1.5    # rad/s at action[2] = +-1
  cable:
    length: 1.0                 # l0, m
    min_length: 0.3             # l_min for the planners, m
    overstretch_tolerance: 0.02 # m, allowed constraint-solver stretch beyond l0
  attachments: null   # list of [x, y] points on the load's surface (load frame), one per robot; null = default layout
  policy_dt: 0.05     # s (20 Hz, the paper's decentralized planner rate)
  substeps: 10        # physics steps per policy step
  solver_iterations: 20
lidar:
  enabled: true
  rays: 64            # over 360 degrees, starting at the robot's heading
  range: 6.0          # m
observation:
  teammates: 4        # nearest k teammates in the observation, padded and masked
cables:
  taut_on: 0.995      # cable becomes taut when length >= taut_on * l0 ...
  slack_off: 0.98     # ... and slack again when length < slack_off * l0 (hysteresis)
reward:
  progress: 1.0       # per metre of load progress toward the goal (potential-based)
  success: 10.0       # bonus when the load reaches the goal
  collision: 0.5      # per new collision event (any body in the team)
  effort: 0.005       # times the mean squared action
  time: 0.0           # per step
termination:
  on_collision: false    # end the episode at the first collision
  max_penetration: 0.15  # m; deeper contact penetration is a physics blow-up
  max_speed: 20.0        # m/s; faster bodies or NaN state are a physics blow-up
