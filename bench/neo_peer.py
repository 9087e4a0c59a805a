"""Peer baseline: one control step of NEO (Robotics Toolbox for Python), timed.

NEO is the reactive controller a user would otherwise pick: ``roboticstoolbox-python``'s
``examples/neo.py`` (Haviland and Corke). This module rebuilds that example's scene without the
Swift viewer (Panda at ``qr``, two spheres of radius 0.05 m moving at 0.2 m/s along -y, target
sphere at (0.6, -0.2, 0.0) m) and times exactly one control step: from the current joint
configuration q [rad] to the joint velocity qd [rad/s]. A step is the end-effector pose and
``p_servo`` twist, the Jacobians (``jacobe``, ``jacobm``), the joint-limit velocity damper, the
collision velocity dampers of every Panda link (panda_link1 .. panda_hand) against every obstacle,
the QP set-up and the quadprog solve through ``qpsolvers``, all as neo.py writes them
(:func:`collidability_ros.evaluation.neo.neo_step` with its defaults, the port the sweep's
``neo`` measure runs too; the sweep replaces RTB's collision dampers, whose distance Jacobian
is in the wrong frame, see :func:`~collidability_ros.evaluation.neo.collision_dampers`).

Two adaptations to roboticstoolbox 1.5.0 / qpsolvers 4, neither of which changes the maths:

- ``joint_velocity_damper`` now takes q first; neo.py's ``(ps, pi, n)`` call raises a TypeError,
  so the step passes ``panda.q`` explicitly.
- ``qpsolvers.solve_qp`` has no default solver any more; ``solver='quadprog'`` is named.

The step also refreshes the world poses of the Panda's collision shapes from q
(``_update_link_tf`` + ``update``, what ``Robot.closest_point`` does). neo.py left that to the old
Swift ``env.step``; Swift 2.x no longer does it, and without it the collision dampers would use
stale link poses. It is counted in the step, as any controller has to compute it.

Timed states come from one untimed closed-loop episode of the example (q += qd dt with dt = 0.01 s,
obstacles moved by their velocity, as Swift's ``env.step(0.01)`` does), so the samples cover the
approach with and without active collision constraints.

Run as a script (inside .venv-bench, see bench/setup_bench_env.sh)::

    taskset -c 1 .venv-bench/bin/python bench/neo_peer.py --repeats 2000
    .venv-bench/bin/python bench/neo_peer.py --sanity
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import sys
import time

import numpy as np
import roboticstoolbox as rtb
import spatialgeometry as sg
import spatialmath as sm

from collidability_ros.core.exceptions import InputError, NumericalError
from collidability_ros.evaluation.neo import neo_step

__all__ = ['NeoScene', 'run_episode', 'time_neo_step', 'environment_info', 'main']

N_JOINTS = 7
"""Number of Panda joints NEO controls (neo.py's ``n``)."""

DT = 0.01
"""Control period [s] of neo.py's ``env.step(0.01)``."""

OBSTACLE_SPEED = 0.2
"""Obstacle speed [m/s], along -y in the world frame, as in neo.py."""


class NeoScene:
    """The scene of neo.py without the viewer: a Panda, two moving spheres and a goal pose."""

    def __init__(self) -> None:
        """Build the Panda at ``qr``, the two obstacles and the goal ``Tep`` as neo.py does."""
        self.panda = rtb.models.Panda()
        self.panda.q = self.panda.qr
        self.n = N_JOINTS
        s0 = sg.Sphere(radius=0.05, pose=sm.SE3(0.52, 0.4, 0.3))
        s0.v = [0, -OBSTACLE_SPEED, 0, 0, 0, 0]
        s1 = sg.Sphere(radius=0.05, pose=sm.SE3(0.1, 0.35, 0.65))
        s1.v = [0, -OBSTACLE_SPEED, 0, 0, 0, 0]
        self.collisions = [s0, s1]
        self.p_WT = np.array([0.6, -0.2, 0.0])  # target sphere centre [m]
        self.Tep = self.panda.fkine(self.panda.q)
        self.Tep.A[:3, 3] = self.p_WT
        self.link_start = self.panda.link_dict['panda_link1']
        self.link_end = self.panda.link_dict['panda_hand']
        self.last_collision_rows = 0
        # Collision shapes' world poses for the initial q (Swift's env.add did this).
        self.panda._update_link_tf(self.panda.q)
        self.panda.update()

    def set_state(self, q: np.ndarray, p_WO: np.ndarray) -> None:
        """Set the joint configuration q [rad] and the obstacle centres p_WO (2x3) [m]."""
        self.panda.q = q
        for shape, p in zip(self.collisions, p_WO, strict=True):
            T = shape.T.copy()
            T[:3, 3] = p
            shape.T = T

    def obstacle_positions(self) -> np.ndarray:
        """Return the obstacle centres p_WO (2x3) [m] in the world frame."""
        return np.array([shape.T[:3, 3] for shape in self.collisions])

    def step(self) -> tuple[np.ndarray, bool]:
        """One NEO control step from ``panda.q``: return (qd [rad/s], arrived).

        Mirrors neo.py's ``step()`` up to (and including) ``panda.qd[:n] = qd[:n]``; the viewer's
        ``env.step`` is not part of it.
        """
        panda = self.panda
        n = self.n
        # World poses of the collision shapes for the current q (see module docstring).
        panda._update_link_tf(panda.q)
        panda.update()
        # neo.py's step (the port the sweep's 'neo' measure shares): its defaults are neo.py's
        # speed bounds, error, RTB's joint velocity damper and link_collision_damper.
        step = neo_step(panda, panda.q, self.Tep, self.collisions, self.link_start, self.link_end)
        panda.qd[:n] = step.qd
        self.last_collision_rows = step.collision_rows
        return step.qd, step.arrived

    def advance(self, qd: np.ndarray, dt: float = DT) -> None:
        """Integrate one period dt [s] as Swift's ``env.step(dt)``: q += qd dt, obstacles move."""
        panda = self.panda
        q = panda.q.copy()
        q[: self.n] += qd * dt
        panda.q = np.clip(q, panda.qlim[0], panda.qlim[1])
        for shape in self.collisions:
            T = shape.T.copy()
            T[:3, 3] += np.asarray(shape.v[:3]) * dt
            shape.T = T

    def min_obstacle_distance(self) -> float:
        """Smallest signed distance [m] between the Panda's collision shapes and an obstacle."""
        self.panda._update_link_tf(self.panda.q)
        self.panda.update()
        links, _, _ = self.panda.get_path(start=self.link_start, end=self.link_end)
        d_min = math.inf
        for link in links:
            for link_col in link.collision:
                for shape in self.collisions:
                    d, _, _ = link_col.closest_point(shape, 10.0)
                    if d is not None:
                        d_min = min(d_min, d)
        return d_min


def run_episode(max_steps: int = 3000, scene: NeoScene | None = None) -> dict:
    """Run neo.py's closed loop until arrival (or max_steps) and return what it did.

    The returned dict has ``arrived`` (bool), ``steps``, ``final_position_error_m`` (end-effector
    to target [m]), ``initial_position_error_m``, ``min_obstacle_distance_m`` (over the episode),
    ``max_abs_qd_rad_s``, ``all_finite`` and ``states`` (list of (q, p_WO) before each step).
    """
    scene = scene if scene is not None else NeoScene()
    p_start = scene.panda.fkine(scene.panda.q).t
    states = []
    d_min = scene.min_obstacle_distance()
    qd_max = 0.0
    finite = True
    arrived = False
    steps = 0
    while steps < max_steps:
        states.append((scene.panda.q.copy(), scene.obstacle_positions()))
        qd, arrived = scene.step()
        steps += 1
        finite = finite and bool(np.all(np.isfinite(qd)))
        qd_max = max(qd_max, float(np.max(np.abs(qd))))
        if arrived or not finite:
            break
        scene.advance(qd)
        d_min = min(d_min, scene.min_obstacle_distance())
    p_end = scene.panda.fkine(scene.panda.q).t
    return {
        'arrived': bool(arrived),
        'steps': steps,
        'initial_position_error_m': float(np.linalg.norm(scene.p_WT - p_start)),
        'final_position_error_m': float(np.linalg.norm(scene.p_WT - p_end)),
        'min_obstacle_distance_m': float(d_min),
        'max_abs_qd_rad_s': qd_max,
        'all_finite': finite,
        'states': states,
    }


def time_neo_step(repeats: int, warmup: int = 50, max_steps: int = 3000) -> dict:
    """Time ``repeats`` single NEO control steps; return median, p10, p90 [µs] and n.

    States are taken evenly along one untimed closed-loop episode of neo.py's scenario (cycled
    when repeats exceeds its length); setting each state is not timed, only ``NeoScene.step``.
    The dict also has ``collision_rows_median`` (active collision-damper rows per step) and
    ``episode_steps``.
    """
    if repeats < 1:
        raise InputError('repeats', repeats, 'must be >= 1')
    scene = NeoScene()
    episode = run_episode(max_steps=max_steps, scene=scene)
    states = episode['states']
    if not episode['all_finite']:
        raise NumericalError('NEO produced a non-finite qd in the reference episode')
    idx = np.linspace(0, len(states) - 1, num=min(repeats, len(states))).astype(int)
    order = [int(idx[k % len(idx)]) for k in range(repeats)]

    scene = NeoScene()
    for k in range(warmup):
        scene.set_state(*states[order[k % len(order)]])
        scene.step()

    samples_ns = np.empty(repeats, dtype=np.int64)
    rows = np.empty(repeats, dtype=np.int64)
    clock = time.perf_counter_ns
    gc.collect()
    for k, i in enumerate(order):
        scene.set_state(*states[i])
        t0 = clock()
        qd, _ = scene.step()
        samples_ns[k] = clock() - t0
        rows[k] = scene.last_collision_rows
        if not np.all(np.isfinite(qd)):
            raise NumericalError(f'NEO produced a non-finite qd at episode step {i}')
    us = samples_ns / 1e3
    return {
        'median_us': float(np.median(us)),
        'p10_us': float(np.percentile(us, 10)),
        'p90_us': float(np.percentile(us, 90)),
        'n': int(repeats),
        'collision_rows_median': float(np.median(rows)),
        'episode_steps': len(states),
    }


def environment_info() -> dict:
    """Versions, CPU affinity, BLAS variables and threadpoolctl's view, for the record."""
    from importlib import metadata

    versions = {}
    for dist in (
        'roboticstoolbox-python',
        'spatialgeometry',
        'spatialmath-python',
        'qpsolvers',
        'quadprog',
        'numpy',
        'scipy',
        'coal',
        'pin',
    ):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    blas_vars = {
        k: os.environ.get(k)
        for k in (
            'OPENBLAS_CORETYPE',
            'OPENBLAS_L2_SIZE',
            'OPENBLAS_NUM_THREADS',
            'OMP_NUM_THREADS',
            'MKL_NUM_THREADS',
        )
    }
    try:
        from threadpoolctl import threadpool_info

        pools = threadpool_info()
    except ImportError:
        pools = None
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else None
    return {
        'python': sys.version.split()[0],
        'platform': platform.platform(),
        'cpu_affinity': affinity,
        'versions': versions,
        'blas_env': blas_vars,
        'threadpoolctl': pools,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: print the timing (or, with --sanity, the episode check) as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=1000, help='timed steps (default 1000)')
    parser.add_argument('--warmup', type=int, default=50, help='untimed steps first (default 50)')
    parser.add_argument(
        '--sanity', action='store_true', help='run one closed-loop episode and check it converges'
    )
    args = parser.parse_args(argv)
    if args.sanity:
        result = run_episode()
        result.pop('states')
        ok = result['arrived'] and result['all_finite'] and result['min_obstacle_distance_m'] > 0
        print(json.dumps({'sanity': result, 'ok': ok}, indent=2))
        return 0 if ok else 1
    result = time_neo_step(args.repeats, warmup=args.warmup)
    print(json.dumps({'neo_step': result, 'environment': environment_info()}, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
