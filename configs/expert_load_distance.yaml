# The expert with 0.1 m instead of 0.03 m between each robot's box and the load in its decentralized planner
# (the robot-robot distance is 0.1 m too); not the default, and not measured with the default's per-node slack.
# `cabletow eval --policy expert:configs/expert_load_distance.yaml ...`
decentralized: {load_distance: 0.1}
