name: open_field
description: Free space; tow the load 6 m to the goal.
n_robots: 3
load: nominal
max_cycles: 600
bounds: [-3.0, -4.0, 10.0, 4.0]
start: {x: 0.0, y: 0.0, theta: 0.0}
goal: {x: 6.0, y: 0.0, tolerance: 0.3}
obstacles: []
