name: diagonal_gap
description: A slanted wall next to an obstacle; the goal is behind the wall (the paper's Fig. 6c).
n_robots: 3
load: nominal
max_cycles: 1800
bounds: [-3.0, -4.5, 11.0, 4.5]
start: {x: 0.0, y: 0.0, theta: 0.0}
goal: {x: 7.5, y: 2.0, tolerance: 0.3}
obstacles:
  - box: {center: [4.2, 1.6], size: [0.4, 4.0], angle: -35.0}   # slanted wall
  - box: {center: [4.6, -2.6], size: [1.2, 1.2]}                # obstacle below the wall
