"""Benchmark of one controller step (:meth:`RedundancyController.step`), with NEO as the peer.

Cases (each law, kinematic and dynamic, collidability measure with the exact gradient):

* ``paper``: the paper arm of ``config/paper_{kinematic,dynamic}.yaml`` (4 links, 2 spheres);
* ``panda``: the Franka Panda of ``example-robot-data`` (fingers fixed: 7 DoF), one ellipsoid per
  link fitted between joints (:func:`fit_ellipsoid_between_joints`), end effector
  ``panda_hand``, starting at NEO's ``qr``, with 1, 8, 64 and 256 spheres moving towards the arm;
* ``panda_neo_scene``: the Panda against NEO's two moving spheres (``bench/neo_peer.py``), the
  case compared with NEO's step;
* ``panda_shipped`` and ``panda_unfiltered``: ``config/panda_<law>.yaml`` as shipped (safety
  filter on) and the same without the filter, each along its own closed loop; the shipped
  cases at 1 and 8 spheres also time, right after each step, the controller without the
  filter along its own closed loop (``paired``: the ratio under the same load, step by step)
  and on the filtered loop's states (``same_states``);
* ``panda_limits``: the ``panda/<law>/8`` case with the joint position limits as hard bounds
  (``joint_limits.enabled``, the URDF limits; the ``panda`` cases run without them, as before
  issue 8), and ``panda_sns``: the same with ``saturation: sns``.

Every case runs a closed loop (Euler integration of the commanded velocity, or of the forward
dynamics for torques, at the control period) and times only the ``step`` calls, so the samples
cover the states the controller really meets. The process is pinned to one core
(``os.sched_setaffinity``) and the garbage collector is disabled while timing. Reported per
case: median, p10 and p90 [µs] of ``repeats`` steps and the region counts of the last step.

Per case, in the same process and run (``--cold-repeats`` > 0, the default):

* ``floor``: the Pinocchio calls the step makes, on the same model and the same states, and
  nothing more. They are traced from one step (every ``pinocchio`` function wrapped,
  :func:`trace_pinocchio_calls`): forward kinematics with the joint Jacobians and their time
  variation (``computeJointJacobiansTimeVariation``; for the dynamic law ``computeAllTerms``,
  which also gives CRBA and the non-linear effects), the end-effector frame placement,
  Jacobian and Jacobian time variation, ``updateFramePlacements`` and one frame Jacobian per
  link ellipsoid. The calls are replayed as straight-line code with their own ``pin.Data`` on
  the recorded states of the timed steps, back to back (``floor.median_us``), and also right
  after each timed step (``floor.in_loop_median_us``). For the dynamic law
  ``floor.separate_dynamics_median_us`` times the alternative of ``computeAllTerms``: the three
  calls the law needs of it (``computeJointJacobiansTimeVariation``, ``crba``,
  ``nonLinearEffects``). ``step_over_floor`` is the ratio of the medians (target <= 3).
* ``cold``: the same closed loop with a ``time.sleep`` of one control period before each
  timed step, and the floor on the same states after its own sleep (``cold.floor``);
  ``cold_over_hot`` = cold step median / hot step median (target <= 1.5),
  ``cold_floor_over_hot_floor`` the same for the floor. Hot and cold run in ``ROUNDS``
  alternating blocks so that both see the same load of the (shared) machine.

In the same run it also times:

* NEO's step (``bench/neo_peer.py:time_neo_step``; needs ``.venv-bench``, see
  ``bench/setup_bench_env.sh``): in this process when roboticstoolbox imports, else in a
  subprocess of ``.venv-bench/bin/python``;
* with ``--baseline REV``, the same cases with the package and the scenario files
  (``config/``) as they were at git revision REV (exported with ``git archive`` to a
  temporary directory) and with this tree, both as
  subprocesses on the same core in alternating turns: the "before" column and the speed-up,
  the median over turns of before / now, and for the shipped cases each tree's filter ratios
  (``same_states``, ``paired``) over its own turns (``baseline_cases``, ``baseline_turns_now``);
* the kernels' first-use cost: compile with an empty ``NUMBA_CACHE_DIR`` and load from it.

Run (see ``bench/run_all.sh``)::

    .venv-bench/bin/python bench/bench_controller.py --baseline c9e428e

``--cases paper panda/dynamic`` times only the cases whose names start so.

The safety filter's cost (``bench/results_controller_safety.json``, issue 17)::

    nice -n 0 .venv/bin/python bench/bench_controller.py --cases panda_unfiltered \
        panda_shipped/kinematic/1 panda_shipped/kinematic/8 panda_shipped/dynamic/1 \
        panda_shipped/dynamic/8 --repeats 1000 --cold-repeats 0 --neo-repeats 0 \
        --no-first-use --baseline 5c3885f --output bench/results_controller_safety.json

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
CONFIG = REPO / 'config'
"""The scenario files the cases load; a ``--baseline`` subprocess points it at its own tree's."""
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
    from collidability_ros.core.config.scenario import load_scenario
    from collidability_ros.core.control.controller import TrajectorySpec
    from collidability_ros.core.laws.dynamic_law import DynamicLawConfig
    from collidability_ros.core.laws.kinematic_law import KinematicLawConfig
    from collidability_ros.core.model.robot import RobotModel

    robot = RobotModel.from_urdf(panda_urdf(), 'panda_hand', None, gravity_m_s2=(0, 0, -9.81))
    base = load_scenario(CONFIG / f'paper_{law}.yaml').controller.controller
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
    from collidability_ros.core.model.obstacles import SphereObstacles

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
    from collidability_ros.core.model.obstacles import SphereObstacles

    p = [[0.52, 0.4, 0.3], [0.1, 0.35, 0.65]]
    return SphereObstacles(p, [[0.0, -0.2, 0.0]] * 2, [0.05, 0.05])


def build_cases(only: tuple[str, ...] = ()):
    """Name -> (robot, controller config, q0, obstacles), built with the imported package.

    ``only``: name prefixes; the Panda cases are not built when none of them can match.
    """
    from collidability_ros.core.config.scenario import load_scenario

    cases = {}
    with_panda = not only or any('panda'.startswith(o) or o.startswith('panda') for o in only)
    for law in ('kinematic', 'dynamic'):
        s = load_scenario(CONFIG / f'paper_{law}.yaml')
        cases[f'paper/{law}/2'] = (
            s.controller.robot,
            s.controller.controller,
            s.plant.q0,
            s.tracker.scripted,
        )
    for law in ('kinematic', 'dynamic') if with_panda else ():
        robot, cfg = panda_controllers(law)
        limited = without_limits = cfg
        if 'joint_limits' in {f.name for f in fields(cfg)}:  # a baseline may predate them
            from collidability_ros.core.model.limits import JointLimitConfig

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
    if with_panda:
        cases.update(shipped_panda_cases())
    return cases


def shipped_panda_cases():
    """The shipped Panda files (limits, SNS, plane, self-collision) against the same robot bare.

    ``panda_shipped/<law>/<n>``: ``config/panda_<law>.yaml`` as it is (safety filter on);
    ``panda_unfiltered/<law>/<n>`` (1 and 8 spheres): the same without the safety filter
    (issue 17's ratio);
    ``panda_bare/<law>/8``: its robot and gains with joint limits off, task scaling, no plane,
    no self-collision and no filter, the step those extras are judged against (same ellipsoids,
    same obstacles).
    """
    from collidability_ros.core.config.scenario import load_scenario
    from collidability_ros.core.model.limits import JointLimitConfig

    cases = {}
    for law in ('kinematic', 'dynamic'):
        s = load_scenario(CONFIG / f'panda_{law}.yaml')
        robot, cfg, q0 = s.controller.robot, s.controller.controller, s.plant.q0
        if not {'joint_limits', 'plane', 'self_collision'} <= {f.name for f in fields(cfg)}:
            return {}  # a baseline that predates them: no bare robot to compare with
        law_cfg = replace(getattr(cfg, law), saturation='scale')
        # Without the safety filter too (a baseline before it has no such field).
        no_filter = {'safety': None} if 'safety' in {f.name for f in fields(cfg)} else {}
        bare = replace(
            cfg,
            joint_limits=JointLimitConfig(enabled=False),
            plane=None,
            self_collision=None,
            **{law: law_cfg},
            **no_filter,
        )
        cases[f'panda_bare/{law}/8'] = (robot, bare, q0, panda_obstacles(robot, 8))
        if no_filter:
            unfiltered = replace(cfg, **no_filter)
            for count in (1, 8):
                obstacles = panda_obstacles(robot, count)
                cases[f'panda_unfiltered/{law}/{count}'] = (robot, unfiltered, q0, obstacles)
        for count in (1, 8, 64):
            cases[f'panda_shipped/{law}/{count}'] = (robot, cfg, q0, panda_obstacles(robot, count))
    return cases


def _is_pinocchio_function(value) -> bool:
    """True for the algorithms pinocchio exports (Boost.Python functions, not classes)."""
    kind = type(value)
    return kind.__name__ == 'function' and kind.__module__ == 'Boost.Python'


def trace_pinocchio_calls(controller, q, v, obstacles, t_s: float = 0.0) -> list:
    """The Pinocchio calls of one ``controller.step(t_s, q, v, obstacles)``, as a replay plan.

    Every function of the ``pinocchio`` module is wrapped for the one step (the core calls
    them as ``pin.<name>``), and each call is kept as ``(name, args)`` with the model, the data
    and the state arrays replaced by the tags ``'model'``, ``'data'``, ``'q'``, ``'v'``; other
    arguments (frame ids, reference frames) are kept as they are. An argument that is none of
    these is an error: the floor would not be the step's calls. ``v`` must differ from ``q``.
    """
    calls = []
    originals = {k: f for k, f in vars(pin).items() if _is_pinocchio_function(f)}

    def tag(arg):
        if isinstance(arg, pin.Model):
            return 'model'
        if isinstance(arg, pin.Data):
            return 'data'
        if isinstance(arg, np.ndarray):
            for name, value in (('q', q), ('v', v)):
                if arg.shape == value.shape and np.array_equal(arg, value):
                    return name
            raise ValueError(f'pinocchio call with an array that is neither q nor v: {arg}')
        return arg

    def wrapped(name, function):
        def call(*args, **kwargs):
            if kwargs:
                raise ValueError(f'pin.{name} called with keywords {sorted(kwargs)}')
            calls.append((name, tuple(tag(a) for a in args)))
            return function(*args)

        return call

    try:
        for name, function in originals.items():
            setattr(pin, name, wrapped(name, function))
        controller.step(t_s, q, v, obstacles)
    finally:
        for name, function in originals.items():
            setattr(pin, name, function)
    if not calls or calls[0][1][:2] != ('model', 'data'):
        raise ValueError(f'unexpected pinocchio calls of the step: {calls}')
    return calls


def with_frame_jacobians(plan: list, robot) -> list:
    """``plan`` with one ``getFrameJacobian`` per link ellipsoid frame it does not ask for.

    The step uses every ellipsoid's frame Jacobian but computes them from the joint Jacobians
    in its own compiled call (``RobotModel.ellipsoid_kinematics``); the floor keeps Pinocchio's
    own way to get them, as issue 12 defines it (the frame Jacobians the step uses), so that
    it does not shrink when the step stops calling Pinocchio for them.
    """
    asked = {args[2] for name, args in plan if name == 'getFrameJacobian'}
    extra = [
        ('getFrameJacobian', ('model', 'data', frame_id, pin.LOCAL_WORLD_ALIGNED))
        for frame_id in robot.ellipsoid_frame_ids
        if frame_id not in asked
    ]
    return plan + extra


def floor_function(model, data, plan: list):
    """``floor(q, v)``: the calls of ``plan`` (``trace_pinocchio_calls``) on ``model, data``.

    Generated as straight-line code (``f0(model, data, q, v)``, ``f1(model, data, 11, c0)``,
    ...) so that the floor has no replay overhead: fewer Python operations than the core's own
    ``pin.<name>(...)`` calls.
    """
    namespace = {'model': model, 'data': data}
    lines = ['def floor(q, v):', *_call_lines(plan, namespace, '')]
    exec('\n'.join(lines), namespace)  # noqa: S102 - names and constants of our own plan
    return namespace['floor']


def _call_lines(plan: list, namespace: dict, assign: str) -> list[str]:
    """One line ``[r<k> = ]f<k>(args)`` per call of ``plan``.

    Its functions and constants go into ``namespace``; ``assign`` ``'r'`` keeps each result as
    ``r<k>``, ``''`` drops it.
    """
    lines = []
    for k, (name, args) in enumerate(plan):
        namespace[f'f{k}'] = getattr(pin, name)
        names = []
        for j, arg in enumerate(args):
            if isinstance(arg, str):
                names.append(arg)
            else:
                namespace[f'c{k}_{j}'] = arg
                names.append(f'c{k}_{j}')
        target = f'{assign}{k} = ' if assign else ''
        lines.append(f'    {target}f{k}({", ".join(names)})')
    return lines


def python_floor_function(robot, data, plan: list, obstacles):
    """``python_floor(q, v)``: the floor plus what any step written in Python adds to it.

    After the calls of ``plan``: read the placement of every link ellipsoid
    (``data.oMf[f].np``, and the ``.np`` of each placement a call returned), take M and N when
    the law computed them, and hand all of it, with the Jacobians the calls returned, q, v and
    the obstacle arrays, to one compiled function that does nothing. None of the law's
    arithmetic: a step whose math were all compiled into one call still costs this much, so
    step / floor cannot go below ``python_floor / floor`` in Python.
    """
    from numba import njit

    namespace = {'model': robot.model, 'data': data, 'oMf': data.oMf}
    lines, passed = ['def python_floor(q, v):', *_call_lines(plan, namespace, 'r')], ['q', 'v']
    # What each call returns decides what is read: arrays as they are, placements as .np.
    probe = robot.create_data()
    q, v = pin.neutral(robot.model), np.zeros(robot.nv)
    for k, (name, args) in enumerate(plan):
        values = [{'model': robot.model, 'data': probe, 'q': q, 'v': v}.get(a, a) for a in args]
        value = getattr(pin, name)(*values)
        if isinstance(value, np.ndarray):
            passed.append(f'r{k}')
        elif isinstance(value, pin.SE3):
            lines.append(f'    p{k} = r{k}.np')
            passed.append(f'p{k}')
    for i, frame_id in enumerate(robot.ellipsoid_frame_ids):
        lines.append(f'    e{i} = oMf[{frame_id}].np')
        passed.append(f'e{i}')
    if any(name == 'computeAllTerms' for name, _ in plan):
        lines.append('    M, nle = data.M, data.nle')
        passed += ['M', 'nle']
    for name in ('p_WO', 'v_WO', 'radius'):
        namespace[name] = np.ascontiguousarray(getattr(obstacles, name), dtype=float)
        passed.append(name)
    params = ', '.join(f'a{i}' for i in range(len(passed)))
    exec(f'def noop({params}):\n    return 0.0', namespace)  # noqa: S102 - our own names
    namespace['noop'] = njit(namespace['noop'])
    lines.append(f'    noop({", ".join(passed)})')
    exec('\n'.join(lines), namespace)  # noqa: S102 - names and constants of our own plan
    return namespace['python_floor']


def separate_dynamics_plan(plan: list) -> list | None:
    """The plan with ``computeAllTerms`` as the three calls the law needs of it, or None.

    ``computeJointJacobiansTimeVariation`` (kinematics, J, Jdot), ``crba`` (M) and
    ``nonLinearEffects`` (N): the alternative to one ``computeAllTerms`` pass, timed to show
    which of the two is the cheaper floor.
    """
    names = [name for name, _ in plan]
    if 'computeAllTerms' not in names:
        return None
    out = []
    for name, args in plan:
        if name == 'computeAllTerms':
            out += [
                ('computeJointJacobiansTimeVariation', args),
                ('crba', args[:3]),
                ('nonLinearEffects', args),
            ]
        else:
            out.append((name, args))
    return out


def _stats(samples_ns: np.ndarray) -> dict:
    us = samples_ns / 1e3
    return {
        'median_us': float(np.median(us)),
        'p10_us': float(np.percentile(us, 10)),
        'p90_us': float(np.percentile(us, 90)),
        'n': int(len(us)),
    }


def pinocchio_floors(robot, cfg, q0, obstacles) -> tuple[list, list]:
    """The step's traced Pinocchio calls and the floors to time: ``(plan, [(key, floor)])``.

    ``'floor'`` replays the plan; for the dynamic law also ``'separate_dynamics'``
    (:func:`separate_dynamics_plan`). Each floor has its own ``pin.Data``.
    """
    from collidability_ros.core.control.controller import RedundancyController

    # The second step of a fresh controller at q0, with a velocity that is not q.
    q = np.array(q0, dtype=float)
    v = 1e-3 * np.arange(1, robot.nv + 1)
    tracer = RedundancyController(robot, cfg)
    tracer.step(0.0, q, v, obstacles)
    plan = with_frame_jacobians(
        trace_pinocchio_calls(tracer, q, v, obstacles, cfg.control_period_s), robot
    )
    floors = [('floor', floor_function(robot.model, robot.create_data(), plan))]
    floors.append(('python', python_floor_function(robot, robot.create_data(), plan, obstacles)))
    separate = separate_dynamics_plan(plan)
    if separate is not None:
        alternative = floor_function(robot.model, robot.create_data(), separate)
        floors.append(('separate_dynamics', alternative))
    return plan, floors


ROUNDS = 3
"""Blocks of hot and cold timing per case, in turns (see :func:`time_case`)."""


def _share(total: int, parts: int, index: int) -> int:
    """Size of block ``index`` when ``total`` is cut into ``parts`` near-equal blocks."""
    return total // parts + (index < total % parts)


def time_floors(functions: list, states: np.ndarray, nq: int, warmup: int) -> np.ndarray:
    """Time each ``f(q, v)`` on each state, in turns, in a hot loop: shape (len(functions), n).

    The floor itself: only these calls back to back, after ``warmup`` untimed rounds.
    """
    clock = time.perf_counter_ns
    samples = np.empty((len(functions), len(states)), dtype=np.int64)
    for k in range(warmup):
        state = states[k % len(states)]
        for f in functions:
            f(state[:nq], state[nq:])
    for k, state in enumerate(states):
        q, v = state[:nq], state[nq:]
        for i, f in enumerate(functions):
            t0 = clock()
            f(q, v)
            samples[i, k] = clock() - t0
    return samples


def time_case(
    robot,
    cfg,
    q0,
    obstacles,
    repeats: int,
    warmup: int,
    cold_repeats: int = 0,
    same_states_cfg=None,
) -> dict:
    """Time ``repeats`` steps along a closed loop (after ``warmup`` untimed steps).

    With ``same_states_cfg`` (a controller configuration), two more controllers of that
    configuration step, timed, right after each hot timed step: one on the same time, state
    and obstacles (its command is not applied; ``same_states``), one along its own closed loop
    from the same start (``paired``): the step of that configuration under the same load of
    the machine, step by step.

    With ``cold_repeats`` > 0 also, in the same loops: the floor, i.e. the step's own Pinocchio
    calls (traced from one step, :func:`trace_pinocchio_calls`) on the same model and state
    (own ``pin.Data``), timed right after each timed step; and the cold case, ``cold_repeats``
    steps of the same closed loop each after a ``time.sleep`` of one control period, and the
    floor on the same states, each after its own sleep.
    """
    from collidability_ros.core.control.controller import RedundancyController

    controller = RedundancyController(robot, cfg)
    other = paired = None
    if same_states_cfg is not None:
        other = RedundancyController(robot, same_states_cfg)
        paired = RedundancyController(robot, same_states_cfg)
    plant, paired_plant = robot.create_data(), robot.create_data()
    dt = cfg.control_period_s
    dynamic = cfg.law == 'dynamic'
    clock = time.perf_counter_ns
    plan, floors = [], []
    if cold_repeats > 0:
        plan, floors = pinocchio_floors(robot, cfg, q0, obstacles)
    loop = {'out': None, 'states': None, 'other_ns': None, 'paired_ns': None}

    def advance(q, v, command):
        """The plant over one control period: (q, v) after ``command``."""
        if dynamic:
            v = v + dt * pin.aba(robot.model, paired_plant, q, v, command)
        else:
            v = command
        return pin.integrate(robot.model, q, v * dt), v

    def closed_loop(count: int, sleep_s: float = 0.0):
        """``count`` timed steps and floor calls; ``sleep_s`` > 0: each after a sleep."""
        loop['states'] = states = np.empty((count, robot.nq + robot.nv))
        step_ns = np.empty(count, dtype=np.int64)
        floor_ns = np.empty((len(floors), count), dtype=np.int64)
        loop['other_ns'] = other_ns = np.zeros(count, dtype=np.int64)
        loop['paired_ns'] = paired_ns = np.zeros(count, dtype=np.int64)
        q, v, t, out = np.array(q0, dtype=float), np.zeros(robot.nv), 0.0, None
        for k in range(count):
            # Restart the episode every 1000 steps (1 s): the samples stay near the start.
            if k % 1000 == 0:
                q, v, t = np.array(q0, dtype=float), np.zeros(robot.nv), 0.0
                controller.reset()
                if other is not None:
                    other.reset()
                    paired.reset()
                    q2, v2 = q.copy(), v.copy()
            for i, (_, floor) in enumerate(floors):
                if sleep_s > 0.0:  # cold: the floor first, each after its sleep
                    time.sleep(sleep_s)
                    t0 = clock()
                    floor(q, v)
                    floor_ns[i, k] = clock() - t0
            if sleep_s > 0.0:
                time.sleep(sleep_s)
            t0 = clock()
            out = controller.step(t, q, v, obstacles)
            step_ns[k] = clock() - t0
            if other is not None and sleep_s == 0.0:
                t0 = clock()
                other.step(t, q, v, obstacles)
                other_ns[k] = clock() - t0
                t0 = clock()
                command = paired.step(t, q2, v2, obstacles).command
                paired_ns[k] = clock() - t0
                q2, v2 = advance(q2, v2, command)
            states[k, : robot.nq], states[k, robot.nq :] = q, v
            for i, (_, floor) in enumerate(floors):
                if sleep_s == 0.0:  # hot: the floor right after the step, same state
                    t0 = clock()
                    floor(q, v)
                    floor_ns[i, k] = clock() - t0
            if dynamic:
                a = pin.aba(robot.model, plant, q, v, out.command)
                v = v + dt * a
            else:
                v = out.command
            q = pin.integrate(robot.model, q, v * dt)
            t += dt
            if not (np.isfinite(q).all() and np.isfinite(v).all()):
                raise FloatingPointError('closed loop diverged')
        loop['out'] = out
        return step_ns, floor_ns

    # Hot and cold in ROUNDS alternating blocks, so that both see the same load of the machine.
    rounds = ROUNDS if cold_repeats > 0 else 1
    keys = ('step', 'in_loop', 'floor', 'cold', 'cold_floor', 'other', 'paired')
    parts = {key: [] for key in keys}
    gc.collect()
    gc.disable()
    try:
        closed_loop(warmup)
        for r in range(rounds):
            step_ns, in_loop_ns = closed_loop(_share(repeats, rounds, r))
            parts['step'].append(step_ns)
            parts['other'].append(loop['other_ns'])
            parts['paired'].append(loop['paired_ns'])
            parts['in_loop'].append(in_loop_ns)
            regions = np.bincount(loop['out'].measure.pairs.region.ravel(), minlength=5)
            if cold_repeats > 0:
                functions = [f for _, f in floors]
                parts['floor'].append(time_floors(functions, loop['states'], robot.nq, warmup))
                cold_ns, cold_floor_ns = closed_loop(_share(cold_repeats, rounds, r), dt)
                parts['cold'].append(cold_ns)
                parts['cold_floor'].append(cold_floor_ns)
    finally:
        gc.enable()
    step_ns = np.concatenate(parts['step'])
    if cold_repeats > 0:
        in_loop_ns = np.concatenate(parts['in_loop'], axis=1)
        floor_ns = np.concatenate(parts['floor'], axis=1)
        cold_ns = np.concatenate(parts['cold'])
        cold_floor_ns = np.concatenate(parts['cold_floor'], axis=1)
    result = _stats(step_ns)
    if other is not None:
        result['same_states'] = _stats(np.concatenate(parts['other']))
        result['paired'] = _stats(np.concatenate(parts['paired']))
    if cold_repeats > 0:
        result['floor'] = _stats(floor_ns[0])
        result['floor']['calls'] = [name for name, _ in plan]
        result['floor']['in_loop_median_us'] = float(np.median(in_loop_ns[0]) / 1e3)
        for i, (key, _) in enumerate(floors[1:], start=1):
            result['floor'][f'{key}_median_us'] = float(np.median(floor_ns[i]) / 1e3)
            result['floor'][f'{key}_cold_median_us'] = float(np.median(cold_floor_ns[i]) / 1e3)
        result['cold'] = _stats(cold_ns)
        result['cold']['sleep_s'] = dt
        result['cold']['floor'] = _stats(cold_floor_ns[0])
        result['step_over_floor'] = result['median_us'] / result['floor']['median_us']
        result['python_floor_over_floor'] = (
            result['floor']['python_median_us'] / result['floor']['median_us']
        )
        result['cold_over_hot'] = result['cold']['median_us'] / result['median_us']
        result['cold_floor_over_hot_floor'] = (
            result['cold']['floor']['median_us'] / result['floor']['median_us']
        )
    result.update(
        {
            'links': len(robot.ellipsoids),
            'dof': robot.nv,
            'obstacles': obstacles.count,
            'regions_last_step': dict(
                zip(('far', 'spline', 'cone', 'contact', 'still'), regions.tolist(), strict=True)
            ),
        }
    )
    return result


def run_cases(
    repeats: int, warmup: int, cold_repeats: int = 0, only: tuple[str, ...] = ()
) -> dict:
    """Time every case (or those whose name starts with one of ``only``) with this package."""
    results = {}
    for name, case in build_cases(only).items():
        if only and not name.startswith(only):
            continue
        # The shipped Panda with its filter: also the step without it on the same states.
        cfg = case[1]
        same = None
        if name.startswith('panda_shipped/') and getattr(cfg, 'safety', None) is not None:
            if name.rsplit('/', 1)[1] in ('1', '8'):
                same = replace(cfg, safety=None)
        r = time_case(
            *case, repeats=repeats, warmup=warmup, cold_repeats=cold_repeats, same_states_cfg=same
        )
        results[name] = r
        line = f'  {name:28s} {r["median_us"]:9.1f} us'
        if 'floor' in r:
            floor, cold = r['floor']['median_us'], r['cold']['median_us']
            line += f'  floor {floor:6.1f} us  cold {cold:6.1f} us'
        print(line, file=sys.stderr, flush=True)
    return results


def run_subprocess(python: str, args: list[str], env: dict | None = None) -> dict:
    """Run this script (or another) in a subprocess and parse the JSON on its last line."""
    proc = subprocess.run(
        [python, *args], capture_output=True, text=True, env=env, check=False, cwd=REPO
    )
    if proc.returncode != 0:
        raise RuntimeError(f'{args[0]} failed:\n{proc.stderr[-3000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


BASELINE_ROUNDS = 3
"""Turns of this tree and the baseline, each a subprocess, for the "before" column."""


def baseline_cases(
    rev: str, repeats: int, warmup: int, cpu: int, only: tuple[str, ...] = ()
) -> tuple[dict, dict]:
    """The hot step of the cases with the package at git ``rev`` and with this tree.

    Both as subprocesses on the same core, in ``BASELINE_ROUNDS`` alternating turns, so that
    both see the same spells of the shared machine. Returns ``(before, speedup, this_tree)``:
    per case the baseline's medians over turns (:func:`_over_turns`), the median over turns of
    the per-turn ratio baseline / this tree (``median``, ``p10``), and this tree's medians
    over its turns.
    """
    args = [str(Path(__file__)), '--cases-only', '--repeats', str(repeats)]
    args += ['--warmup', str(warmup), '--cpu', str(cpu), '--cold-repeats', '0']
    args += ['--cases', *only] if only else []
    turns: dict[str, list] = {'before': [], 'now': []}
    with tempfile.TemporaryDirectory() as tmp:
        # The package and its own scenario files: this tree's files may carry keys REV's
        # loader does not know (and REV's cases are REV's shipped files).
        archive = subprocess.run(
            ['git', 'archive', rev, 'collidability_ros', 'config'],
            cwd=REPO,
            capture_output=True,
            check=True,
        )
        subprocess.run(['tar', '-x', '-C', tmp], input=archive.stdout, check=True)
        trees = {'before': dict(os.environ, PYTHONPATH=tmp), 'now': dict(os.environ)}
        trees['now'].pop('PYTHONPATH', None)
        tree_args = {'before': ['--config-dir', str(Path(tmp) / 'config')], 'now': []}
        for _ in range(BASELINE_ROUNDS):
            for key, env in trees.items():
                result = run_subprocess(sys.executable, args + tree_args[key], env)
                if result['package'].startswith(tmp) != (key == 'before'):
                    raise RuntimeError(f'{key} imported the wrong package: {result["package"]}')
                turns[key].append(result['cases'])
    before, speedup, this_tree = {}, {}, {}
    for name in turns['before'][0]:
        if name not in turns['now'][0]:
            continue
        old = [t[name] for t in turns['before']]
        now = [t[name] for t in turns['now']]
        before[name], this_tree[name] = _over_turns(old), _over_turns(now)
        speedup[name] = {
            k: float(
                np.median([o[f'{k}_us'] / n[f'{k}_us'] for o, n in zip(old, now, strict=True)])
            )
            for k in ('median', 'p10')
        }
    return before, speedup, this_tree


def _over_turns(results: list[dict]) -> dict:
    """A case's medians over turns: the step's and, when timed, ``same_states``, ``paired``."""
    out = {k: float(np.median([r[k] for r in results])) for k in ('median_us', 'p10_us')}
    for key in ('same_states', 'paired'):  # the step without the filter, beside it
        if all(key in r for r in results):
            out[key] = {'median_us': float(np.median([r[key]['median_us'] for r in results]))}
    return out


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
        'import numpy as np; '
        'from collidability_ros.core.measures.collidability import primary_motion; '
        'primary_motion(np.eye(3, 4), np.zeros((3, 4)), np.zeros(3)); '
        'print(time.perf_counter() - t)'
    )
    baseline = (
        'import time; t = time.perf_counter(); import numpy, pinocchio; '
        'import collidability_ros.core.control.controller; print(time.perf_counter() - t)'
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


def _in_tree(path: str) -> str:
    """``path`` relative to the repository when inside it, else only its file name."""
    try:
        return str(Path(path).resolve().relative_to(REPO))
    except ValueError:
        return f'(outside the tree) {Path(path).name}'


def print_table(results: dict) -> None:
    """Ratios first (step / floor, cold / hot), then this machine's absolute times [us]."""
    cases, before = results['cases'], results.get('baseline_cases') or {}
    head = f'{"case":28s} {"step/floor":>10s} {"py/floor":>8s} {"cold/hot":>8s}'
    head += f' {"floor c/h":>9s} |'
    head += f' {"step":>6s} {"p10":>6s} {"p90":>6s} {"floor":>6s} {"cold":>6s} {"c.floor":>7s}'
    print(f'{"":68s}| this machine [us] (medians; p10, p90 of the step)')
    print(head + (f' {"before":>7s} {"speedup":>7s}' if before else ''))
    for name, r in cases.items():
        ratios = f'{"":10s} {"":8s} {"":8s} {"":9s}'
        floor = f'{"":6s} {"":6s} {"":7s}'
        if 'floor' in r:
            ratios = f'{r["step_over_floor"]:9.1f}x {r["python_floor_over_floor"]:7.2f}x'
            ratios += f' {r["cold_over_hot"]:7.2f}x'
            ratios += f' {r["cold_floor_over_hot_floor"]:8.2f}x'
            floor = f'{r["floor"]["median_us"]:6.1f} {r["cold"]["median_us"]:6.1f}'
            floor += f' {r["cold"]["floor"]["median_us"]:7.1f}'
        line = f'{name:28s} {ratios} | {r["median_us"]:6.1f} {r["p10_us"]:6.1f}'
        line += f' {r["p90_us"]:6.1f} {floor}'
        b = before.get(name, {}).get('median_us')
        if b:
            line += f' {b:7.1f} {results["speedup"][name]["median"]:6.2f}x'
        print(line)
    print(
        'floor: the Pinocchio calls of the step replayed on the same model and states; '
        'py: the floor plus reading its results and one empty compiled call taking them '
        '(what any Python step adds); cold: each after a sleep of one control period'
    )
    for law in ('kinematic', 'dynamic'):
        for count in (1, 8):
            on = cases.get(f'panda_shipped/{law}/{count}')
            off = cases.get(f'panda_unfiltered/{law}/{count}')
            if on and off:
                print(
                    f'safety filter ({law}, Panda, {count} spheres): step '
                    f'{on["median_us"]:.1f} us with, {off["median_us"]:.1f} us without: '
                    f'{on["median_us"] / off["median_us"]:.2f}x'
                )
            same, paired = (on or {}).get('same_states'), (on or {}).get('paired')
            if same and paired:
                print(
                    '  interleaved step by step: without the filter on its own loop '
                    f'{paired["median_us"]:.1f} us: {on["median_us"] / paired["median_us"]:.2f}x;'
                    f" on the filtered loop's states {same['median_us']:.1f} us: "
                    f'{on["median_us"] / same["median_us"]:.2f}x'
                )
            name = f'panda_shipped/{law}/{count}'
            turns = (
                (f'baseline {results.get("baseline")}', before),
                ('this tree', results.get('baseline_turns_now') or {}),
            )
            for label, tree in turns:  # the subprocess turns of --baseline, side by side
                r = tree.get(name, {})
                if 'same_states' in r and 'paired' in r:
                    print(
                        f'  {label} (subprocess turns): step {r["median_us"]:.1f} us with the '
                        f'filter, {r["median_us"] / r["paired"]["median_us"]:.2f}x paired, '
                        f'{r["median_us"] / r["same_states"]["median_us"]:.2f}x same states'
                    )
    neo = results.get('neo')
    if neo:
        print(f'NEO step (Panda, 2 moving spheres): median {neo["median_us"]:.1f} us')
        for law, ratio in results.get('neo_over_ours', {}).items():
            ours = cases[f'panda_neo_scene/{law}/2']['median_us']
            print(f'  ours ({law}) {ours:.1f} us -> NEO / ours = {ratio:.1f}x')
    cost = results.get('first_use')
    if cost:
        print(
            f'first use: import {cost["import_controller_s"]:.2f} s; first measure '
            f'{cost["first_measure_compile_s"]:.1f} s cold, '
            f'{cost["first_measure_cached_s"]:.2f} s cached'
        )


def main(argv: list[str] | None = None) -> int:
    global CONFIG  # --config-dir: the scenario files the cases load
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=2000, help='timed steps per case')
    parser.add_argument('--warmup', type=int, default=200, help='untimed steps first')
    parser.add_argument(
        '--cold-repeats',
        type=int,
        default=300,
        help='timed steps (and floor calls) after a sleep of one control period (0: no floor)',
    )
    parser.add_argument(
        '--cases', nargs='+', default=(), metavar='PREFIX', help='only cases starting so'
    )
    parser.add_argument('--cpu', type=int, default=max(os.sched_getaffinity(0)), help='core')
    parser.add_argument('--baseline', metavar='REV', help='also time the package at git REV')
    parser.add_argument('--neo-repeats', type=int, default=1000, help='timed NEO steps (0: skip)')
    parser.add_argument('--no-first-use', action='store_true', help='skip the compile timing')
    parser.add_argument('--cases-only', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--config-dir', type=Path, default=CONFIG, help=argparse.SUPPRESS)
    parser.add_argument('--output', type=Path, default=HERE / 'results_controller.json')
    args = parser.parse_args(argv)
    CONFIG = args.config_dir
    os.sched_setaffinity(0, {args.cpu})
    import collidability_ros

    only = tuple(args.cases)
    if args.cases_only:
        cases = run_cases(args.repeats, args.warmup, args.cold_repeats, only)
        print(json.dumps({'package': collidability_ros.__file__, 'cases': cases}))
        return 0

    results = {
        'environment': {
            'python': sys.version.split()[0],
            'platform': platform.platform(),
            'cpu': args.cpu,
            'numpy': np.__version__,
            'pinocchio': pin.__version__,
            # Where the package was imported from, relative to this tree (no machine path).
            'package': _in_tree(collidability_ros.__file__),
            'git_head': subprocess.run(
                ['git', 'rev-parse', '--short', 'HEAD'], cwd=REPO, capture_output=True, text=True
            ).stdout.strip(),
            'loadavg': os.getloadavg(),
        },
        'repeats': args.repeats,
        'cold_repeats': args.cold_repeats,
    }
    print('timing this tree', file=sys.stderr)
    results['cases'] = run_cases(args.repeats, args.warmup, args.cold_repeats, only)
    if args.baseline:
        print(f'timing baseline {args.baseline}', file=sys.stderr)
        results['baseline'] = args.baseline
        results['baseline_cases'], results['speedup'], results['baseline_turns_now'] = (
            baseline_cases(args.baseline, args.repeats, args.warmup, args.cpu, only)
        )
    if args.neo_repeats > 0:
        print('timing NEO', file=sys.stderr)
        results['neo'] = neo_step(args.neo_repeats, args.cpu)
        if results['neo']:
            results['neo_over_ours'] = {
                law: results['neo']['median_us']
                / results['cases'][f'panda_neo_scene/{law}/2']['median_us']
                for law in ('kinematic', 'dynamic')
                if f'panda_neo_scene/{law}/2' in results['cases']
            }
    if not args.no_first_use:
        results['first_use'] = first_use_cost()
    args.output.write_text(json.dumps(results, indent=2) + '\n')
    print_table(results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
