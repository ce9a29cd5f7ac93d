# PPO. The baseline of a paper env comes from conf/hparams/<env>_ppo.yaml; any other env
# (env=gymnasium, a config of your own) trains with these: Stable-Baselines3's documented
# PPO defaults (gamma 0.99, n_steps 2048, batch 64, 10 epochs, ...), 1e6 steps as rl-zoo
# trains its MuJoCo entries. Brax envs (env=brax) take Brax's: conf/hparams/brax_ppo.yaml.
name: ppo
learning_rate: 3.0e-4
one_minus_gamma: 0.01  # gamma 0.99
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.0
vf_coef: 0.5
batch_size: 64
n_steps: 2048
n_epochs: 10
n_envs: 1
net_arch: [64, 64]
training_steps: 1000000
eval_every_steps: 100000  # 10 evaluations at the full budget
