# RL Baselines3 Zoo hyperparameters for the gait residual of BertCrawlResidual-v0: PPO on the
# four gait entries (pace, margin target, stride, overlap) over the `crossing` suite, the recipe
# of policies/pretrained/gait_overlap_ppo (docs/residual-rl.md) but started from the expert
# (zero mean; the Zoo cannot set the action net's bias that `bert-crawl train --gait-init` sets).
#
#   pip install -e ".[rl,zoo]"
#   python -m rl_zoo3.train --algo ppo --env BertCrawlResidual-v0 --gym-packages policies \
#       --conf-file policies/learning/zoo/ppo.yml --eval-freq -1 -f runs/zoo
#
# `--env-kwargs` overrides env_kwargs below, each value a Python expression:
#   --env-kwargs terrain_suite:"'rough'" time_limit:60.0 gait_height:True
BertCrawlResidual-v0:
  n_envs: 2
  n_timesteps: 6000
  policy: MlpPolicy
  n_steps: 64
  batch_size: 64
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  normalize: false
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.5)"
  env_kwargs:
    terrain_suite: crossing
    time_limit: 120.0
    residual_scale: 0.05
    include_expert_action: true
    include_phase: true
    gait_residual: true
    joint_residual: false
    gait_overlap: true
    margin_weight: 2.0
