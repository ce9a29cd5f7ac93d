# The study as its code ran it: what produced the published data (`make published-data`)
# (github.com/ADA-research/combined_hpo_and_reward_shaping, commit 0012b92). Per (env, algo)
# differences: conf/protocol_variant/<env>_<algo>_as_run.yaml; Brax SAC reward scaling:
# conf/protocol_scaling/<env>_sac_<scaling>_as_run.yaml. README, "Protocols", has the table.
name: as_run
fitness: best_periodic  # DEHB is told the best periodic evaluation (the authors' callback)
incumbent: any_fidelity  # the authors' sweeper took the incumbent at any fidelity
alpha: searched  # dehb/rs on Brax SAC: alpha stays in DEHB's space (their sac_hpo_randrshape)
