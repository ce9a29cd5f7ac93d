# A tenth of the paper's steps (learning starts and evaluation interval scale with it).
name: small
step_scale: {default: 0.1}
eval_episodes: 32
final_eval_episodes: 64
