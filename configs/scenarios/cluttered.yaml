name: cluttered
description: Three obstacles between start and goal (the paper's Fig. 6e).
n_robots: 3
load: nominal
max_cycles: 1800
bounds: [-3.0, -4.5, 12.0, 4.5]
start: {x: 0.0, y: 0.0, theta: 0.0}
goal: {x: 9.0, y: 1.0, tolerance: 0.3}
obstacles:
  - box: {center: [3.0, -1.6], size: [0.8, 0.8]}
  - box: {center: [5.0, 1.8], size: [0.8, 0.8]}
  - box: {center: [7.0, -0.8], size: [0.8, 0.8]}
