# The expert with one slack per obstacle over the decentralized planners' whole horizon (baselines.decentralized,
# `slack_per_node: false`): a margin violated at node 1 then relaxes every node (docs/expert.md).
# `cabletow eval --policy expert:configs/expert_shared_slack.yaml ...`
decentralized: {slack_per_node: false}
