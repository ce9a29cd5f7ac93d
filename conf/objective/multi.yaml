# O_mo = E[o_goal] -/+ sigma[o_goal] (the penalty points towards worse). The authors ran
# 0.5/0.5 (same optimum, half the scale): objective.mean_weight=0.5 objective.std_weight=0.5.
name: multi
mean_weight: 1.0
std_weight: 1.0
