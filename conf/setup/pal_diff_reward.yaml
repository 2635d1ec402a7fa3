# @package _global_
# Two DDPG-PALs with different goals: agent 1 is indifferent between +-phi_opt, agent 2 prefers
# +phi_opt. Limits widened to [-10, 10]. Writes value_analysis.json (V_1 at +-phi_opt).
setup: pal_diff_reward
controllers: [pal, pal]
env:
  control_limit: 10.0
  total_control_limit: 20.0
  rewards: [diff_goal_symmetric, diff_goal_positive]
partner:
  span_s: 100.0          # the authors' code for this setup: last 100 s ...
  fraction: 0.02         # ... and 2 % of it per update (8 minibatches per step)
