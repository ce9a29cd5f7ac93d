# The study as the paper's text describes it (the default). The other protocol, `as_run`, is
# what produced the published data; README, "Protocols", lists every difference.
name: as_printed
fitness: reevaluated  # DEHB is told the selected checkpoint re-evaluated on fresh episodes
incumbent: full_budget  # the sweep's incumbent: the best trial at the full budget
alpha: drawn  # dehb/rs on Brax SAC: alpha is drawn at random with the reward weights
