# @package _global_
# Two DDPG-PALs with different goals: agent 1 is indifferent between +-phi_opt, agent 2 prefers
# +phi_opt. Limits widened to [-10, 10]. Writes value_analysis.json (V_1 at +-phi_opt).
setup: pal_diff_reward       # run name
controllers: [pal, pal]      # two DDPG-PALs
env:                         # environment overrides
  control_limit: 10.0        # limits widened to [-10, 10]
  total_control_limit: 20.0  # gym dynamics only: the sum of both widened limits
  rewards: [diff_goal_symmetric, diff_goal_positive]  # agent 1 indifferent between +-phi_opt, agent 2 prefers +phi_opt
partner:                     # identification overrides
  span_s: 100.0          # the authors' code for this setup: last 100 s ...
  fraction: 0.02         # ... and 2 % of it per update (8 minibatches per step)
