# @package _global_
# Two DDPG-PALs: identification of the partner and learning in the internal simulation.
setup: pal
controllers: [pal, pal]
env:
  rewards: [cooperative, cooperative]
