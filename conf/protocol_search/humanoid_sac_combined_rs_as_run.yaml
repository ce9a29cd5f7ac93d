# @package _global_
# Humanoid SAC dehb/rs as run: the batch choices were {512, 1024, 2024}, a typo of 2048 in
# config_brax_humanoid/search_space/sac_hpo_randrshape.yaml; 20 of the 50 published
# evaluation rows of this cell trained with 2024.
search_space:
  hpo:
    batch_size: choice(512, 1024, 2024)
