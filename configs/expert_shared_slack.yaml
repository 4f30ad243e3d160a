# The expert with one slack per obstacle over the decentralized planners' whole horizon (baselines.decentralized,
# `slack_per_node: false`): a margin violated at node 1 then relaxes every node (docs/expert.md). The bounded
# duals and the swept boxes of the same section (`signed_distance: false`, `moving_slots: false`) keep the
# configuration whose narrow_gap seed-15 contacts docs/expert.md traces.
# `cabletow eval --policy expert:configs/expert_shared_slack.yaml ...`
decentralized: {slack_per_node: false, signed_distance: false, moving_slots: false}
