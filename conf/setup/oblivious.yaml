# @package _global_
# Internal simulation with identification disabled: each agent learns as if it were alone.
setup: oblivious
controllers: [oblivious, oblivious]
env:
  rewards: [cooperative, cooperative]
