# The expert with the exact-friction escape (docs/expert.md, "Escape when the load does not follow the plan"):
# after a stall whose plan's own net cable pull stayed below the load's friction (creep, which the smooth model
# lets such a pull make), the next 5 replans plan with the exact stick/slip model.  Not the default.
# `cabletow eval --policy expert:configs/expert_exact_escape.yaml ...`
escape_exact_replans: 5
escape_exact_when: creep
