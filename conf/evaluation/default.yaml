# Evaluation on the canonical env: deterministic actions, batched over parallel envs.
select: best  # best: the best periodic evaluation by the objective (paper); last
n_envs: null  # parallel evaluation envs (one batched policy call per step); null: the env's
# `evaluation_envs` (LunarLander 32, Wipe 4; Brax runs every episode in parallel in JAX)
# What the sweeper is told: reevaluated (the selected checkpoint on fresh reset seeds) or
# best_periodic (its periodic evaluation, as the study's code did); set by the protocol.
fitness: ${protocol.fitness}
