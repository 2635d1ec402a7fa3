# @package _global_
# Our default: batched imagination and networks that learn in few updates, so that two PALs
# keep up with real time on a 2-core CPU (see README, "Compute budget").
preset: fast                 # preset name, written into summaries
ddpg:                        # networks that learn in few updates
  actor_cells: [64, 64]        # 2x64 ReLU actor
  critic_cells: [64, 64]       # 2x64 ReLU critic
  activation: relu             # ReLU hidden layers
  actor_output: tanh           # tanh scaled to the limit: exploration never saturates
  init: default                # PyTorch's initialisation
  tau: 0.005                 # target update rate
  batch_size: 256            # minibatch
  noise: gaussian              # Gaussian noise, std 0.3 x limit
partner:                     # identification: the authors' code for the swing-up setups
  span_s: 20.0                 # the authors' code: last 20 s, 10 % = 8 minibatches per step
  fraction: 0.1                # 10 % of the buffer per update
imagination:                 # 8 updates per real step on 64 imagined pendulums
  n_envs: 64                   # 64 imagined pendulums at once
  round_interval_s: 0.05       # every real step ...
  steps_per_round: 1           # ... one batched imagined step ...
  updates_per_round: 8         # ... and 8 updates
  buffer_span_s: 10.0          # 10 s of reality = 12800 imagined transitions
