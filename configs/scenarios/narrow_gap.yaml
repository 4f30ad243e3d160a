name: narrow_gap
description: A row of obstacles with a 2.2 m gap, narrower than the 3 m taut team (the paper's Fig. 6a, heavy load).
n_robots: 3
load: heavy
max_cycles: 1800
bounds: [-3.0, -4.5, 11.0, 4.5]
start: {x: 0.0, y: 0.0, theta: 0.0}
goal: {x: 8.0, y: 0.0, tolerance: 0.3}
obstacles:
  # wall segments at x = 4, leaving a 2.2 m gap centred at y = 0.2
  - box: {center: [4.0, 2.9], size: [0.4, 3.2]}    # y from 1.3 to 4.5
  - box: {center: [4.0, -2.7], size: [0.4, 3.6]}   # y from -4.5 to -0.9
