# Where the authors' code differs from the paper for PPO on LunarLander: 16 envs (the paper's
# best configuration was found in this setting). Their batch choices {512, 1024, 2048} are a
# search-space matter (conf/search).
n_envs: 16
