name: scaling_gap
description: The appendix's scaling test, a 2.4 m gap between two obstacles, for any team size from 1 to 12.
n_robots: 3
load: nominal
max_cycles: 2400
bounds: [-4.0, -6.0, 12.0, 6.0]
start: {x: 0.0, y: 0.0, theta: 0.0}
goal: {x: 8.0, y: 0.0, tolerance: 0.3}
obstacles:
  - box: {center: [4.0, 2.7], size: [1.0, 3.0]}    # y from 1.2 to 4.2
  - box: {center: [4.0, -2.7], size: [1.0, 3.0]}   # y from -4.2 to -1.2
