# The expert without the exact-friction escape (docs/expert.md, "Escape when the load does not follow the plan"):
# every replan uses the smooth friction model, also after a stall whose plan's own cable pull stayed below friction.
# `cabletow eval --policy expert:configs/expert_no_exact_escape.yaml ...`
escape_exact_replans: 0
