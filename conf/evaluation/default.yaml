# Evaluation on the canonical env: deterministic actions, batched over parallel envs.
select: best  # best: the best periodic evaluation by the objective (paper); last
n_envs: 32  # parallel evaluation envs (one batched policy call per step)
