# Effort curve of the ur5 (issue 18): collision rate against median joint motion per
# measure, with and without the safety filter, over a 16x range of the obstacle gain, so that
# "less motion for the same avoidance" is read at matched avoidance, not at one gain.
#   nice -n 10 collidability_sweep config/sweeps/ur5_effort.yaml \
#       --out results/sweeps/ur5_effort --scenes 100 --workers 2
# The scenes are those of ur5.yaml (extends: every distribution from there), kinematic law.
sweep:
  extends: ur5.yaml
  name: ur5_effort
  laws: [kinematic]
  measures: [none, collidability, conventional, none_safe, collidability_safe, conventional_safe]
  # Multiples of the base file's alpha_measure, log-spaced over 16x (none, none_safe run once).
  alpha_factors: [0.25, 0.5, 1.0, 2.0, 4.0]
