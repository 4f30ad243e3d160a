name: random
description: Procedural convex obstacles drawn from the seed; start and goal free, a corridor at least as wide as the load.
n_robots: 3
load: nominal
max_cycles: 1800
bounds: [-3.0, -5.0, 12.0, 5.0]
start: {x: 0.0, y: 0.0, theta: 0.0}
goal: {x: 9.0, y: 0.0, tolerance: 0.3}
obstacles: []
random:
  n_obstacles: [4, 7]        # inclusive range
  radius: [0.3, 0.8]         # m, circumradius of each polygon
  vertices: [3, 7]           # inclusive range
  region: [2.5, -2.5, 7.5, 2.5]  # where obstacle centres are drawn (xmin, ymin, xmax, ymax)
  corridor_margin: 0.05      # m, extra clearance beyond the load's half-width for the corridor check
