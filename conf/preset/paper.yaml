# @package _global_
# The paper's compute budget and networks (appendix tables), for comparison with the paper.
# About 100 DDPG updates per real step per agent: far slower than real time on a CPU.
preset: paper                # preset name, written into summaries
ddpg:                        # the paper's DDPG table
  actor_cells: [16, 16, 16]    # 3x16 sigmoid actor
  critic_cells: [32, 32, 32]   # 3x32 sigmoid critic
  activation: sigmoid        # sigmoid hidden layers
  actor_output: linear         # linear output, clipped when applied
  init: paper_uniform          # U[-1, 1]
  tau: 0.001                 # target update rate
  batch_size: 32             # minibatch
  noise: ou                    # OU theta 0.15, sigma 0.3
partner:                     # the paper's identification table
  span_s: 100.0                # last 100 s of reality
  fraction: 0.1                # 10 % of the buffer per update
imagination:                 # the paper's schedule: about 100 updates per real step
  n_envs: 1                    # one imagined pendulum
  round_interval_s: 0.1        # every 2 real steps ...
  steps_per_round: 200         # ... one 200-step imagined episode ...
  updates_per_round: 200       # ... with one update per imagined step
  buffer_span_s: 10.0          # 10 s of reality = 20000 imagined transitions
