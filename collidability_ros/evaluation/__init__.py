"""Evaluation at scale: random moving-obstacle scenes, their runs and the statistics.

Layering: this package imports :mod:`collidability_ros.core` only (and matplotlib, lazily, for
the figures; roboticstoolbox and dask.distributed, lazily, for NEO and a cluster); the console
script :mod:`collidability_ros.cli.sweep` sits on top of it.

- :mod:`.scenes`: the sweep file (:class:`~.scenes.SweepSpec`) and the scene sampler
  (:func:`~.scenes.sample_scene`, scene k depends only on (seed, k)).
- :mod:`.runner`: one run of one scene (:func:`~.runner.run_one`) and the resumable sweep over
  an executor (:func:`~.runner.run_sweep`).
- :mod:`.analysis`: paired statistics, bootstrap intervals, the safety filter's record and
  price, figures and the summary.
- :mod:`.neo`: NEO (Haviland and Corke) as the ``neo`` measure, on the same plant and scenes
  (roboticstoolbox imported lazily: ``.venv-bench`` only).
- :mod:`.cluster`: real ``dask scheduler`` / ``dask worker`` processes for ``--scheduler``.
"""

__all__: list[str] = []
