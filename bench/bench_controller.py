"""Benchmark of one controller step (:meth:`RedundancyController.step`), with NEO as the peer.

Cases (each law, kinematic and dynamic, collidability measure with the exact gradient):

* ``paper``: the paper arm of ``config/paper_{kinematic,dynamic}.yaml`` (4 links, 2 spheres);
* ``panda``: the Franka Panda of ``example-robot-data`` (fingers fixed: 7 DoF), one ellipsoid per
  link fitted between joints (:func:`fit_ellipsoid_between_joints`), end effector
  ``panda_hand``, starting at NEO's ``qr``, with 1, 8, 64 and 256 spheres moving towards the arm;
* ``panda_neo_scene``: the Panda against NEO's two moving spheres (``bench/neo_peer.py``), the
  case compared with NEO's step;
* ``panda_limits``: the ``panda/<law>/8`` case with the joint position limits as hard bounds
  (``joint_limits.enabled``, the URDF limits; the ``panda`` cases run without them, as before
  issue 8), and ``panda_sns``: the same with ``saturation: sns``.

Every case runs a closed loop (Euler integration of the commanded velocity, or of the forward
dynamics for torques, at the control period) and times only the ``step`` calls, so the samples
cover the states the controller really meets. The process is pinned to one core
(``os.sched_setaffinity``) and the garbage collector is disabled while timing. Reported per
case: median, p10 and p90 [µs] of ``repeats`` steps and the region counts of the last step.

In the same run it also times:

* NEO's step (``bench/neo_peer.py:time_neo_step``; needs ``.venv-bench``, see
  ``bench/setup_bench_env.sh``): in this process when roboticstoolbox imports, else in a
  subprocess of ``.venv-bench/bin/python``;
* with ``--baseline REV``, the same cases with the package as it was at git revision REV
  (exported with ``git archive`` to a temporary directory, run as a subprocess on the same
  core): the "before" column;
* the kernels' first-use cost: compile with an empty ``NUMBA_CACHE_DIR`` and load from it.

Run (see ``bench/run_all.sh``)::

    .venv-bench/bin/python bench/bench_controller.py --baseline c9e428e

Writes ``bench/results_controller.json`` and prints a table. Not a test: no pass/fail.
"""

from __future__ import annotations

import argparse
from dataclasses import fields, replace
import gc
import json
import os
from pathlib import Path
import platform
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
PANDA_QR = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, np.pi / 4])
OBSTACLE_COUNTS = (1, 8, 64, 256)


def panda_urdf() -> Path:
    """The Panda URDF of example-robot-data, with the two finger joints made fixed (7 DoF)."""
    source = (
        Path(pin.__file__).parents[4]
        / 'share/example-robot-data/robots/panda_description/urdf/panda.urdf'
    )
    text = source.read_text()
    text = re.sub(
        r'(<joint name="panda_finger_joint\d" )type="prismatic"', r'\1type="fixed"', text
    )
    out = Path(tempfile.gettempdir()) / f'bench_panda_7dof_{os.getpid()}.urdf'
    out.write_text(text)
    return out


def panda_controllers(law: str):
    """(robot, ControllerConfig) for the Panda, parameters from the paper scenario files."""
    from collidability_ros.core.config import load_scenario
    from collidability_ros.core.controller import TrajectorySpec
    from collidability_ros.core.dynamic_law import DynamicLawConfig
    from collidability_ros.core.kinematic_law import KinematicLawConfig
    from collidability_ros.core.robot import RobotModel

    robot = RobotModel.from_urdf(panda_urdf(), 'panda_hand', None, gravity_m_s2=(0, 0, -9.81))
    base = load_scenario(REPO / 'config' / f'paper_{law}.yaml').controller.controller
    if law == 'kinematic':
        cfg = replace(
            base,
            kinematic=KinematicLawConfig(
                position_gain_per_s=20.0, velocity_limit_rad_s=(2.175,) * 4 + (2.61,) * 3
            ),
            trajectory=TrajectorySpec('constant_velocity', (0.0, -0.2, 0.0), 2.0),
        )
    else:
        cfg = replace(
            base,
            dynamic=DynamicLawConfig(
                position_gain_per_s2=400.0,
                velocity_gain_per_s=40.0,
                nullspace_gain_per_s=20.0,
                torque_limit_nm=(87.0,) * 4 + (12.0,) * 3,
            ),
            trajectory=TrajectorySpec('bang_bang', (0.0, -0.2, 0.0), 2.0),
        )
    return robot, cfg


def panda_obstacles(robot, count: int, seed: int = 0):
    """``count`` spheres (radius 5 cm) 0.2-0.6 m from the links, heading at them at 0.1-0.5 m/s."""
    from collidability_ros.core.obstacles import SphereObstacles

    rng = np.random.default_rng(seed)
    kin = robot.ellipsoid_kinematics(robot.create_data(), PANDA_QR)
    target = kin.p_WC[rng.integers(0, len(kin.a), count)] + rng.normal(0, 0.05, (count, 3))
    offset = rng.normal(size=(count, 3))
    offset *= rng.uniform(0.2, 0.6, (count, 1)) / np.linalg.norm(offset, axis=1, keepdims=True)
    speed = rng.uniform(0.1, 0.5, (count, 1))
    velocity = -offset / np.linalg.norm(offset, axis=1, keepdims=True) * speed
    return SphereObstacles(target + offset, velocity, np.full(count, 0.05))


def neo_scene_obstacles():
    """NEO's two spheres (bench/neo_peer.py): radius 5 cm, moving at 0.2 m/s along -y."""
    from collidability_ros.core.obstacles import SphereObstacles

    p = [[0.52, 0.4, 0.3], [0.1, 0.35, 0.65]]
    return SphereObstacles(p, [[0.0, -0.2, 0.0]] * 2, [0.05, 0.05])


def build_cases():
    """Name -> (robot, controller config, q0, obstacles), built with the imported package."""
    from collidability_ros.core.config import load_scenario

    cases = {}
    for law in ('kinematic', 'dynamic'):
        s = load_scenario(REPO / 'config' / f'paper_{law}.yaml')
        cases[f'paper/{law}/2'] = (
            s.controller.robot,
            s.controller.controller,
            s.plant.q0,
            s.tracker.scripted,
        )
    for law in ('kinematic', 'dynamic'):
        robot, cfg = panda_controllers(law)
        limited = without_limits = cfg
        if 'joint_limits' in {f.name for f in fields(cfg)}:  # a baseline may predate them
            from collidability_ros.core.limits import JointLimitConfig

            without_limits = replace(cfg, joint_limits=JointLimitConfig(enabled=False))
            limited = replace(cfg, joint_limits=JointLimitConfig(enabled=True))
        neo_scene = neo_scene_obstacles()
        cases[f'panda_neo_scene/{law}/2'] = (robot, without_limits, PANDA_QR, neo_scene)
        for count in OBSTACLE_COUNTS:
            obstacles = panda_obstacles(robot, count)
            cases[f'panda/{law}/{count}'] = (robot, without_limits, PANDA_QR, obstacles)
        if limited is not without_limits:
            obstacles = panda_obstacles(robot, 8)
            cases[f'panda_limits/{law}/8'] = (robot, limited, PANDA_QR, obstacles)
            law_cfg = getattr(limited, law)
            if 'saturation' in {f.name for f in fields(law_cfg)}:
                sns = replace(limited, **{law: replace(law_cfg, saturation='sns')})
                cases[f'panda_sns/{law}/8'] = (robot, sns, PANDA_QR, obstacles)
    return cases


def time_case(robot, cfg, q0, obstacles, repeats: int, warmup: int) -> dict:
    """Time ``repeats`` steps along a closed loop (after ``warmup`` untimed steps)."""
    from collidability_ros.core.controller import RedundancyController

    controller = RedundancyController(robot, cfg)
    plant = robot.create_data()
    dt = cfg.control_period_s
    dynamic = cfg.law == 'dynamic'
    clock = time.perf_counter_ns
    samples = np.empty(repeats, dtype=np.int64)
    q, v, t = np.array(q0, dtype=float), np.zeros(robot.nv), 0.0
    out = None
    gc.collect()
    gc.disable()
    try:
        for k in range(warmup + repeats):
            # Restart the episode every 1000 steps (1 s): the samples stay near the start.
            if k % 1000 == 0:
                q, v, t = np.array(q0, dtype=float), np.zeros(robot.nv), 0.0
                controller.reset()
            t0 = clock()
            out = controller.step(t, q, v, obstacles)
            elapsed = clock() - t0
            if k >= warmup:
                samples[k - warmup] = elapsed
            if dynamic:
                a = pin.aba(robot.model, plant, q, v, out.command)
                v = v + dt * a
            else:
                v = out.command
            q = pin.integrate(robot.model, q, v * dt)
            t += dt
            if not (np.isfinite(q).all() and np.isfinite(v).all()):
                raise FloatingPointError('closed loop diverged')
    finally:
        gc.enable()
    us = samples / 1e3
    regions = np.bincount(out.measure.pairs.region.ravel(), minlength=5)
    return {
        'median_us': float(np.median(us)),
        'p10_us': float(np.percentile(us, 10)),
        'p90_us': float(np.percentile(us, 90)),
        'n': int(repeats),
        'links': len(robot.ellipsoids),
        'dof': robot.nv,
        'obstacles': obstacles.count,
        'regions_last_step': dict(
            zip(('far', 'spline', 'cone', 'contact', 'still'), regions.tolist(), strict=True)
        ),
    }


def run_cases(repeats: int, warmup: int) -> dict:
    """Time every case with the package on sys.path."""
    results = {}
    for name, case in build_cases().items():
        results[name] = time_case(*case, repeats=repeats, warmup=warmup)
        print(f'  {name:28s} {results[name]["median_us"]:9.1f} us', file=sys.stderr, flush=True)
    return results


def run_subprocess(python: str, args: list[str], env: dict | None = None) -> dict:
    """Run this script (or another) in a subprocess and parse the JSON on its last line."""
    proc = subprocess.run(
        [python, *args], capture_output=True, text=True, env=env, check=False, cwd=REPO
    )
    if proc.returncode != 0:
        raise RuntimeError(f'{args[0]} failed:\n{proc.stderr[-3000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def baseline_cases(rev: str, repeats: int, warmup: int, cpu: int) -> dict:
    """The cases timed with the package of git revision ``rev`` (subprocess, same core)."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(
            ['git', 'archive', rev, 'collidability_ros'], cwd=REPO, capture_output=True, check=True
        )
        subprocess.run(['tar', '-x', '-C', tmp], input=archive.stdout, check=True)
        env = dict(os.environ, PYTHONPATH=tmp)
        args = [str(Path(__file__)), '--cases-only', '--repeats', str(repeats)]
        args += ['--warmup', str(warmup), '--cpu', str(cpu)]
        result = run_subprocess(sys.executable, args, env)
        if not result['package'].startswith(tmp):
            raise RuntimeError(f'baseline imported the wrong package: {result["package"]}')
        return result['cases']


def neo_step(repeats: int, cpu: int) -> dict | None:
    """NEO's step time: in process if roboticstoolbox imports, else via .venv-bench."""
    sys.path.insert(0, str(HERE))
    try:
        import neo_peer
    except ImportError:
        python = REPO / '.venv-bench' / 'bin' / 'python'
        if not python.exists():
            return None
        code = (
            'import json, os, sys; sys.path.insert(0, "bench"); '
            f'os.sched_setaffinity(0, {{{cpu}}}); import neo_peer; '
            f'print(json.dumps(neo_peer.time_neo_step({repeats})))'
        )
        result = run_subprocess(str(python), ['-c', code])
        result['where'] = 'subprocess (.venv-bench)'
        return result
    result = neo_peer.time_neo_step(repeats)
    result['where'] = 'same process'
    return result


def first_use_cost() -> dict:
    """Seconds to import the controller and run a first measure: cold (compile) and cached."""
    code = (
        'import time; t = time.perf_counter(); '
        'import numpy as np; from collidability_ros.core.collidability import primary_motion; '
        'primary_motion(np.eye(3, 4), np.zeros((3, 4)), np.zeros(3)); '
        'print(time.perf_counter() - t)'
    )
    baseline = (
        'import time; t = time.perf_counter(); import numpy, pinocchio; '
        'import collidability_ros.core.controller; print(time.perf_counter() - t)'
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)

        def seconds(source: str) -> float:
            proc = subprocess.run(
                [sys.executable, '-c', source], env=env, capture_output=True, text=True, check=True
            )
            return float(proc.stdout.strip().splitlines()[-1])

        compile_s = seconds(code)
        cached_s = min(seconds(code) for _ in range(3))
        import_s = min(seconds(baseline) for _ in range(3))
    return {
        'import_controller_s': import_s,
        'first_measure_compile_s': compile_s,
        'first_measure_cached_s': cached_s,
        'note': 'wall time from a fresh interpreter; cold = empty NUMBA_CACHE_DIR',
    }


def print_table(results: dict) -> None:
    cases, before = results['cases'], results.get('baseline_cases') or {}
    print(f'{"case":30s} {"before":>10s} {"median":>10s} {"p10":>9s} {"p90":>9s} {"speedup":>8s}')
    for name, r in cases.items():
        b = before.get(name, {}).get('median_us')
        ratio = f'{b / r["median_us"]:7.1f}x' if b else ''
        b_text = f'{b:10.1f}' if b else ''
        line = f'{name:30s} {b_text:>10s} {r["median_us"]:10.1f} {r["p10_us"]:9.1f}'
        print(f'{line} {r["p90_us"]:9.1f} {ratio:>8s}')
    neo = results.get('neo')
    if neo:
        print(f'NEO step (Panda, 2 moving spheres): median {neo["median_us"]:.1f} us')
        for law in ('kinematic', 'dynamic'):
            ours = cases[f'panda_neo_scene/{law}/2']['median_us']
            print(f'  ours ({law}) {ours:.1f} us -> NEO / ours = {neo["median_us"] / ours:.1f}x')
    cost = results.get('first_use')
    if cost:
        print(
            f'first use: import {cost["import_controller_s"]:.2f} s; first measure '
            f'{cost["first_measure_compile_s"]:.1f} s cold, '
            f'{cost["first_measure_cached_s"]:.2f} s cached'
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=2000, help='timed steps per case')
    parser.add_argument('--warmup', type=int, default=200, help='untimed steps first')
    parser.add_argument('--cpu', type=int, default=max(os.sched_getaffinity(0)), help='core')
    parser.add_argument('--baseline', metavar='REV', help='also time the package at git REV')
    parser.add_argument('--neo-repeats', type=int, default=1000, help='timed NEO steps (0: skip)')
    parser.add_argument('--no-first-use', action='store_true', help='skip the compile timing')
    parser.add_argument('--cases-only', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--output', type=Path, default=HERE / 'results_controller.json')
    args = parser.parse_args(argv)
    os.sched_setaffinity(0, {args.cpu})
    import collidability_ros

    if args.cases_only:
        cases = run_cases(args.repeats, args.warmup)
        print(json.dumps({'package': collidability_ros.__file__, 'cases': cases}))
        return 0

    results = {
        'environment': {
            'python': sys.version.split()[0],
            'platform': platform.platform(),
            'cpu': args.cpu,
            'numpy': np.__version__,
            'pinocchio': pin.__version__,
            'package': collidability_ros.__file__,
            'git_head': subprocess.run(
                ['git', 'rev-parse', '--short', 'HEAD'], cwd=REPO, capture_output=True, text=True
            ).stdout.strip(),
            'loadavg': os.getloadavg(),
        },
        'repeats': args.repeats,
    }
    print('timing this tree', file=sys.stderr)
    results['cases'] = run_cases(args.repeats, args.warmup)
    if args.baseline:
        print(f'timing baseline {args.baseline}', file=sys.stderr)
        results['baseline'] = args.baseline
        results['baseline_cases'] = baseline_cases(
            args.baseline, args.repeats, args.warmup, args.cpu
        )
    if args.neo_repeats > 0:
        print('timing NEO', file=sys.stderr)
        results['neo'] = neo_step(args.neo_repeats, args.cpu)
        if results['neo']:
            results['neo_over_ours'] = {
                law: results['neo']['median_us']
                / results['cases'][f'panda_neo_scene/{law}/2']['median_us']
                for law in ('kinematic', 'dynamic')
            }
    if not args.no_first_use:
        results['first_use'] = first_use_cost()
    args.output.write_text(json.dumps(results, indent=2) + '\n')
    print_table(results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
