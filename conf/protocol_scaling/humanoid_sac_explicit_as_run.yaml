# Humanoid SAC, explicit scaling, as run: the weights are NOT rescaled to the defaults' L1 norm
# (dehb_brax_humanoid/sac_hydra.py tests `if not scale_reward` where Ant tests `if
# scale_reward`): the published incumbents' weights sum to 5.3-16.3. alpha searched as before.
normalization: none
