# The safety filter's gain on the Panda (issue 17): the shipped Panda scenes, kinematic law,
# the filter alone (none_safe) and behind the collidability measure, at the gain below; the
# files of this folder differ only in it and run the same scenes (docs/safety.md).
#   collidability_sweep config/sweeps/filter_gain/panda_g5.yaml \
#     --out results/sweeps/filter_gain/g5 --scenes 100
sweep:
  extends: ../panda.yaml
  laws: [kinematic]
  measures: [none_safe, collidability_safe]
  parameters:
    redundancy_controller:
      safety.gain_per_s: 5.0
