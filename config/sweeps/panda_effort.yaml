# Effort curve of the panda (issue 18): collision rate against median joint motion per
# measure, with and without the safety filter, over a 16x range of the obstacle gain, so that
# "less motion for the same avoidance" is read at matched avoidance, not at one gain.
#   nice -n 10 collidability_sweep config/sweeps/panda_effort.yaml \
#       --out results/sweeps/panda_effort --scenes 100 --workers 2
# The scenes are those of panda.yaml (extends: every distribution from there), kinematic law.
sweep:
  extends: panda.yaml
  name: panda_effort
  laws: [kinematic]
  measures: [none, collidability, conventional, none_safe, collidability_safe, conventional_safe]
  # Multiples of the base file's alpha_measure, log-spaced over 16x (none, none_safe run once).
  alpha_factors: [0.25, 0.5, 1.0, 2.0, 4.0]
