"""In-process runs.

The deterministic composition of tracker, controller and plant, the plant as its node
ticks it, a run's time series and its metrics.
"""
