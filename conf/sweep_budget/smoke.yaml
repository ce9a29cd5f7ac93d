# The sweep at `budget=smoke`: one seed and one bracket, so a sweep finishes in minutes.
seeds: [5]
brackets: {ppo: 1, sac: 1}
