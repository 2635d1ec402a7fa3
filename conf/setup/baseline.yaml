# @package _global_
# Independent DDPG learners acting and learning in reality, each observing the state and its
# partner's previous control. No internal simulation. (The authors ran 15000 s of real time.)
setup: baseline              # run name
controllers: [baseline, baseline]  # independent DDPG learners in reality
env:                         # environment overrides
  observe_partner_action: true  # each observes its partner's previous control
  rewards: [cooperative, cooperative]  # the same goal for both
