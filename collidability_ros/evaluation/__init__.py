"""Evaluation at scale: random moving-obstacle scenes, their runs and the statistics.

Layering: this package imports :mod:`collidability_ros.core` only (and matplotlib, lazily, for
the figures); the console script :mod:`collidability_ros.cli.sweep` sits on top of it.

- :mod:`.scenes`: the sweep file (:class:`~.scenes.SweepSpec`) and the scene sampler
  (:func:`~.scenes.sample_scene`, scene k depends only on (seed, k)).
- :mod:`.runner`: one run of one scene (:func:`~.runner.run_one`) and the resumable sweep over
  an executor (:func:`~.runner.run_sweep`).
- :mod:`.analysis`: paired statistics, bootstrap intervals, figures and the summary.
"""

__all__: list[str] = []
