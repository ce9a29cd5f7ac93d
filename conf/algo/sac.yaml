# SAC. The baseline of a paper env comes from conf/hparams/<env>_sac.yaml; any other env
# (env=gymnasium, a config of your own) trains with these: Stable-Baselines3's documented
# SAC defaults (gamma 0.99, tau 0.005, batch 256, learning starts 100, ...), 1e6 steps as
# rl-zoo trains its MuJoCo entries. Brax envs (env=brax) take Brax's: conf/hparams/brax_sac.yaml.
name: sac
learning_rate: 3.0e-4
one_minus_gamma: 0.01  # gamma 0.99
tau: 0.005
batch_size: 256
n_envs: 1
train_freq: 1
gradient_steps: 1
learning_starts: 100
buffer_size: 1000000
net_arch: [256, 256]
training_steps: 1000000
eval_every_steps: 50000  # 20 evaluations at the full budget
