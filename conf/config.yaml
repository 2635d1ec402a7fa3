# pal-zoo: the complete default run (two DDPG-PALs swinging up the pendulum together).
# Setups are overlays: python -m experiments.train +setup=pal | oblivious | baseline | pal_diff_reward
# Every value is checked at start-up; see experiments/config.py for the schema.
defaults:                # composition order: schema, this file, then the groups below
  - base_config          # the structured schema (typed keys; misspelt keys fail)
  - _self_
  - preset: fast         # compute budget and network preset: fast (default) | paper
  - logger: wandb        # wandb (offline by default) | none
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

seed: 0                  # seeds torch, numpy, random, the env and the exploration noise
setup: default           # the setup's name, written into summaries and run directories
torch_threads: 1         # intra-op torch threads (1: tiny networks are fastest single-threaded)
init_weights: null       # weights.pt of an earlier run: every controller continues from its saved state
controllers: [pal, pal]  # one controller per agent: pal | oblivious | baseline | scripted

env:                     # the shared pendulum (pal_zoo.shared_pendulum_v0 arguments)
  n_agents: 2                 # agents sharing the pendulum
  dynamics: paper             # paper (the printed equation, explicit Euler) | gym (Gym's Pendulum)
  control_limit: 5.0          # each agent's control is clipped to [-limit, limit] (rad/s^2)
  total_control_limit: 10.0   # gym dynamics only: the summed control is clipped to this
  rewards: [cooperative, cooperative]  # per-agent reward names (pal_zoo/rewards.py)
  dt: 0.05                    # step length in seconds
  g: 10.0                     # gravity (m/s^2)
  m: 1.0                      # mass (kg)
  l: 1.0                      # length (m)
  max_speed: 8.0              # gym dynamics only: speed clip (rad/s)
  reset_phi_range: [-3.141592653589793, 3.141592653589793]  # initial angle ~ U(range)
  reset_omega_range: [-8.0, 8.0]  # initial speed ~ U(range)
  observe_partner_action: true    # append partners' previous controls to observations (baseline needs it; PALs use the state only)

reality:                 # the one continuing run of real time
  duration_s: 300.0      # real seconds of the one continuing run
  log_interval_s: 1.0    # real seconds per metrics.csv row and logged step
  gif_last_s: 10.0       # the last seconds of reality written as rollout.gif (0: none)
  progress: true         # show the progress bar

ddpg:                    # the DDPG learner of pal, oblivious and baseline controllers
  actor_cells: [16, 16, 16]    # actor hidden layers
  critic_cells: [32, 32, 32]   # critic hidden layers
  activation: sigmoid          # hidden activation: sigmoid | relu | tanh | elu
  actor_output: linear         # linear (clipped when applied) | tanh (scaled to the limit)
  init: paper_uniform          # paper_uniform (weights U[-b, b], biases 0) | default (PyTorch's)
  init_bound: 1.0              # b of paper_uniform
  actor_lr: 0.001              # actor Adam learning rate
  critic_lr: 0.001             # critic Adam learning rate
  grad_clip: 1.0               # gradient-norm clip per network (0: off)
  fused_adam: true             # torch's fused Adam kernel (same maths, less overhead)
  gamma: 0.99                  # discount factor
  tau: 0.001                   # target network update rate
  batch_size: 32               # minibatch of one update
  warmup: 100                  # transitions in the replay buffer before the first update
  noise: ou                    # exploration noise: ou | gaussian | none
  ou_theta: 0.15               # OU mean reversion (textbook process: dt = 1, no annealing)
  ou_sigma: 0.3                # OU noise scale (units of control)
  gaussian_sigma: 0.3          # Gaussian noise std as a fraction of the control limit
  update_backend: fused        # torchrl (DDPGLoss) | fused (the same losses in plain maths; tested equal)

partner:                 # identification of the partners' aggregated control (pal only)
  enabled: true                # false: the model predicts zero (set by the oblivious kind)
  cells: [16, 16, 16]          # hidden layers of the partner model
  activation: sigmoid          # hidden activation
  init: paper_uniform          # paper_uniform | default
  hidden_init_bound: 1.0       # hidden weights U[-b, b]
  output_init_bound: 0.0001    # output weights U[-b, b]
  lr: 0.01                     # Adam learning rate
  span_s: 100.0                # the identification buffer holds the last span_s of reality
  sampler: cer                 # cer (newest always drawn) | uniform | per (prioritized by error)
  fraction: 0.1                # share of the buffer drawn per identification update
  epochs: 4                    # passes over the drawn samples per update
  minibatch: 20                # minibatch size
  interval_steps: 1            # real steps between identification updates
  per_alpha: 0.6               # per: priority exponent
  per_beta: 0.4                # per: importance-weight exponent
  error_window_s: 10.0         # logged partner error: MSE over the last window of reality

imagination:             # the internal simulation's schedule (pal, oblivious)
  n_envs: 1                    # imagined pendulums stepped at once
  episode_steps: 200           # imagined episode length in steps (10 s simulated)
  round_interval_s: 0.1        # real seconds between rounds of imagination
  steps_per_round: 200         # imagined steps per round
  updates_per_round: 200       # DDPG updates per round, spread between its steps
  buffer_span_s: 10.0          # the RL buffer holds the imagined data of the last span of reality
  reality_start_fraction: 0.0  # share of imagined episodes starting from recent real states

baseline:                # the independent learner's schedule in reality
  update_interval_s: 0.1       # real seconds between learning rounds
  updates_per_round: 1         # DDPG updates per round
  buffer_span_s: 10.0          # the replay buffer holds the last span of reality

scripted:                # scripted partners (controllers entry "scripted")
  law: tanh_feedback           # zero | constant | tanh_feedback | energy_pd | switching | blending
  constant: 0.0                # constant law's control
  gain_phi: 2.0                # tanh_feedback: gain on sin(phi)
  gain_omega: 0.5              # tanh_feedback: gain on omega
  pd_kp: 40.0                  # energy_pd: proportional gain near the top
  pd_kd: 8.0                   # energy_pd: derivative gain near the top
  pd_zone: 0.4                 # energy_pd: |phi| (rad) below which PD takes over
  first: tanh_feedback         # switching/blending: the first law
  second: energy_pd            # switching/blending: the second law
  second_gain_phi: -2.0        # the second law's gain_phi when it is tanh_feedback
  switch_time_s: 30.0          # switching: real time of the switch
  blend_period_s: 60.0         # blending: period of the blend weight

metrics:                 # DESIGN section 4 metrics (experiments/metrics.py)
  target_angle: 0.0            # angle the swing-up metrics measure against (rad)
  tolerance: 0.2               # "near the target" means within this (rad)
  hold_s: 1.0                  # first swing-up: stay near the target this long
  early_window_s: 300.0        # reward per second is also reported over the first window
  settle_window_s: 60.0        # settled angle: median |phi| over the last window
  value_grid: 201              # value analysis: controls in the max_u Q(x, u) grid

hydra:                   # run and sweep directories
  run:
    dir: outputs/${setup}/${now:%Y-%m-%d_%H-%M-%S}_seed${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${setup}_seed${seed}
  job:
    chdir: false
