# @package _global_
# Independent DDPG learners acting and learning in reality, each observing the state and its
# partner's previous control. No internal simulation. (The authors ran 15000 s of real time.)
setup: baseline
controllers: [baseline, baseline]
env:
  observe_partner_action: true
  rewards: [cooperative, cooperative]
