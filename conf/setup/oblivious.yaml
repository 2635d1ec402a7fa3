# @package _global_
# Internal simulation with identification disabled: each agent learns as if it were alone.
setup: oblivious             # run name
controllers: [oblivious, oblivious]  # internal simulation, partner model fixed at zero
env:                         # environment overrides
  rewards: [cooperative, cooperative]  # the same goal for both
