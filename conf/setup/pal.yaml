# @package _global_
# Two DDPG-PALs: identification of the partner and learning in the internal simulation.
setup: pal                   # run name
controllers: [pal, pal]      # two DDPG-PALs
env:                         # environment overrides
  rewards: [cooperative, cooperative]  # the same goal for both
