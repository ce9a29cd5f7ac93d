# O_so = E[o_goal] over the evaluation episodes.
name: single
mean_weight: 1.0
std_weight: 0.0
