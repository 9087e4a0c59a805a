"""How far down a controller step written in Python can go: the step beside two lower bounds.

Issue 12 asks for step / floor <= 3, the floor being the step's own Pinocchio calls
(``bench_controller.py``). This benchmark times, in turns in one process and on the same
state, for the kinematic law with the collidability measure and the paper's Sat:

* ``step``: :meth:`RedundancyController.step` as shipped;
* ``floor``: the traced Pinocchio calls replayed (``bench_controller.pinocchio_floors``);
* ``python_floor``: the floor, plus reading its results and one empty compiled call taking
  them (``bench_controller.python_floor_function``): a step whose whole arithmetic were one
  compiled call still costs this much;
* ``kernel_chain``: the step's own compiled kernels (pseudoinverse, primary motion,
  collidability pairs, manipulability, the joint-limit bounds when the file has them, the
  kinematic law) called back to back on arrays
  allocated once, after the same Pinocchio calls, with no argument checks and no result
  objects: what the step costs as Python calling its kernels, without anything else. Its
  command is checked against the step's before timing, so it does the step's work.

Writes ``bench/results_step_bounds.json`` and prints the ratios to the floor. Not a test.

Run::

    .venv-bench/bin/python bench/step_lower_bounds.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys
import time

import bench_controller as bc
import numpy as np
import pinocchio as pin

HERE = Path(__file__).resolve().parent
CASES = ('paper/kinematic/2', 'panda/kinematic/8', 'panda/kinematic/64')
_LWA = pin.LOCAL_WORLD_ALIGNED


def kernel_chain(robot, cfg, obstacles, t_s: float):
    """``chain(q, v)``: the kinematic step at ``t_s`` as kernel calls on preallocated arrays."""
    from collidability_ros.core._compiled import lazy_kernels
    from collidability_ros.core.model.limits import joint_position_index

    model_k, measures_k, laws_k = (
        lazy_kernels(f'collidability_ros.core.{sub}')() for sub in ('model', 'measures', 'laws')
    )
    model, data = robot.model, robot.create_data()
    ee, ids = robot.ee_frame_id, list(robot.ellipsoid_frame_ids)
    n_links, n, n_obs = len(ids), model.nv, obstacles.count
    law, measure = cfg.kinematic, cfg.collidability
    H, support = np.empty((n_links, 4, 4)), robot._support  # noqa: SLF001 - the step's own
    p_WC, R_WE = np.empty((n_links, 3)), np.empty((n_links, 3, 3))
    J_lin, J_ang = np.empty((n_links, 3, n)), np.empty((n_links, 3, n))
    J_pinv, null_projector, sigma = np.empty((n, 3)), np.empty((n, n)), np.empty(3)
    qdot_d, dqdot_d = np.empty(n), np.empty((n, n))
    gradient, grad_h = np.empty(n), np.empty(n)
    value, distance, phi = (np.empty((n_links, n_obs)) for _ in range(3))
    region = np.empty((n_links, n_obs), dtype=np.int8)
    e, xdot_cmd = np.empty(3), np.empty(3)
    qdot_R, qdot_N, applied, qdot = (np.empty(n) for _ in range(4))
    at_bound, order = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    qdot_task, qdot_null = np.empty(n), np.empty(n)
    a, b = np.ascontiguousarray(robot.a, float), np.ascontiguousarray(robot.b, float)
    predicted = obstacles.at(t_s)
    p_WO, v_WO, radius = (
        np.ascontiguousarray(getattr(predicted, name), float)
        for name in ('p_WO', 'v_WO', 'radius')
    )
    scalars = (
        measure.phi_max_rad,
        measure.distance_floor_m,
        measure.still_speed_m_s,
        measure.sqrt_floor,
        measure.gradient == 'paper',
        measure.transition == 'smooth',
        measure.transition_band_rad,
    )
    oMf, frame_jacobian = data.oMf, pin.getFrameJacobian
    anchor: dict = {}
    jl, limits = cfg.joint_limits, robot.limits
    q_index = joint_position_index(model)
    lower, upper = np.empty(n), np.empty(n)
    limit_args = (limits.lower_rad, limits.upper_rad, law.velocity_limit)
    limit_scalars = (jl.position_margin_rad, jl.braking_deceleration_rad_s2, cfg.control_period_s)

    def chain(q, v):
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        oMe = pin.updateFramePlacement(model, data, ee)
        J6 = frame_jacobian(model, data, ee, _LWA)
        pin.getFrameJacobianTimeVariation(model, data, ee, _LWA)
        pin.updateFramePlacements(model, data)
        for i, frame_id in enumerate(ids):
            H[i] = oMf[frame_id].np
        model_k.frame_kinematics(H, data.J, support, p_WC, R_WE, J_lin, J_ang)
        J, J_e_ang = J6[:3], J6[3:]
        p_WE = oMe.translation.copy()
        if 'trajectory' not in anchor:  # anchored at the first call, as the controller does
            anchor['trajectory'] = cfg.trajectory.build(p_WE)
        x_d, xdot_d, _ = anchor['trajectory'].sample(t_s - cfg.trajectory.start_time_s)
        lam = laws_k.damped_pseudoinverse(
            J, law.singular_value_threshold, law.max_damping, J_pinv, null_projector, sigma
        )
        measures_k.primary_motion(J, J_e_ang, xdot_d, lam, True, qdot_d, dqdot_d)
        measures_k.collidability_pairs(
            p_WC, R_WE, J_lin, J_ang, a, b, p_WO, v_WO, radius, qdot_d, dqdot_d,
            *scalars, gradient, value, region, distance, phi,
        )  # fmt: skip
        measures_k.manipulability(J, J_e_ang, grad_h)
        g = cfg.alpha_measure * gradient + cfg.alpha_manipulability * grad_h
        gain = law.position_gain_per_s
        if not jl.enabled:
            laws_k.kinematic_scale_step(
                J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, law.velocity_limit,
                1e-9, e, xdot_cmd, qdot_R, qdot_N, applied, qdot, at_bound,
            )  # fmt: skip
            return qdot
        theta = q[q_index]
        model_k.joint_limit_bounds(theta, theta, *limit_args, *limit_scalars, False, lower, upper)
        laws_k.kinematic_bounded_step(
            J, J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, lower, upper, False,
            sigma[-1], law.singular_value_threshold, law.max_damping, 1e-9,
            e, xdot_cmd, qdot_R, qdot_N, qdot, qdot_task, qdot_null, order, at_bound,
        )  # fmt: skip
        return qdot

    return chain


def _median_us(function, calls: int) -> float:
    clock = time.perf_counter_ns
    start = clock()
    for _ in range(calls):
        function()
    return (clock() - start) / calls / 1e3


def time_case(name: str, rounds: int, calls: int) -> dict:
    """Each variant ``calls`` times per round, the variants in turns; medians over rounds."""
    from collidability_ros.core.control.controller import RedundancyController

    robot, cfg, q0, obstacles = bc.build_cases((name,))[name]
    plain = cfg.plane is None and cfg.self_collision is None and not cfg.orientation
    if cfg.law != 'kinematic' or cfg.measure != 'collidability' or not plain:
        raise ValueError(f'{name}: the kernel chain is the kinematic collidability step only')
    if cfg.kinematic.saturation != 'scale' or cfg.alpha_joint_limits != 0.0:
        raise ValueError(f'{name}: the kernel chain has neither SNS nor the joint-range term')
    q = np.array(q0, dtype=float)
    v = 1e-3 * np.arange(1, robot.nv + 1)
    t_s = cfg.control_period_s
    controller = RedundancyController(robot, cfg)
    controller.step(0.0, q, v, obstacles)
    chain = kernel_chain(robot, cfg, obstacles, t_s)
    chain(q, v)  # anchors its trajectory where the controller anchored its own
    step_command = controller.step(t_s, q, v, obstacles).command
    gap = float(np.max(np.abs(chain(q, v) - step_command)))
    if not gap <= 1e-12 * (1.0 + float(np.max(np.abs(step_command)))):
        raise RuntimeError(f'{name}: the kernel chain differs from the step by {gap}')
    _, floors = bc.pinocchio_floors(robot, cfg, q0, obstacles)
    variants = {
        'step': lambda: controller.step(t_s, q, v, obstacles),
        'floor': lambda: floors[0][1](q, v),
        'python_floor': lambda: floors[1][1](q, v),
        'kernel_chain': lambda: chain(q, v),
    }
    for function in variants.values():  # warm up (and compile the empty call)
        _median_us(function, 200)
    samples = {key: [] for key in variants}
    for _ in range(rounds):
        for key, function in variants.items():
            samples[key].append(_median_us(function, calls))
    result = {key: float(np.median(values)) for key, values in samples.items()}
    result['over_floor'] = {key: result[key] / result['floor'] for key in variants}
    result['command_gap'] = gap
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=5, help='turns of all variants')
    parser.add_argument('--calls', type=int, default=1000, help='calls per variant and turn')
    parser.add_argument('--cpu', type=int, default=max(os.sched_getaffinity(0)), help='core')
    parser.add_argument('--output', type=Path, default=HERE / 'results_step_bounds.json')
    args = parser.parse_args(argv)
    os.sched_setaffinity(0, {args.cpu})
    results = {
        'python': sys.version.split()[0],
        'pinocchio': pin.__version__,
        'loadavg': os.getloadavg(),
        'cases': {name: time_case(name, args.rounds, args.calls) for name in CASES},
    }
    args.output.write_text(json.dumps(results, indent=2) + '\n')
    print(f'{"case":20s} {"step":>7s} {"kernels":>8s} {"py floor":>8s} | this machine [us]: step')
    for name, r in results['cases'].items():
        x = r['over_floor']
        print(
            f'{name:20s} {x["step"]:6.1f}x {x["kernel_chain"]:7.1f}x {x["python_floor"]:7.1f}x'
            f' | {r["step"]:.1f}, kernels {r["kernel_chain"]:.1f}, python floor '
            f'{r["python_floor"]:.1f}, floor {r["floor"]:.1f}'
        )
    print("ratios to the floor (the step's Pinocchio calls); target of issue 12: step <= 3x")
    print(f'(written to {args.output})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
