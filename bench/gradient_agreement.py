"""How far the paper's gradient (eq. 35-39) is from the exact one on the paper scenarios.

Replays the states of an in-process run with the exact gradient and evaluates both gradients of
the collidability measure at every tick where the measure is active. Writes
``bench/results_gradient.json`` and prints a table of cosine similarities.
"""

from __future__ import annotations

from dataclasses import replace
import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.measures.collidability import collidability, primary_motion
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.simulation.simulator import simulate

ROOT = Path(__file__).resolve().parents[1]


def agreement(name: str) -> dict:
    scenario = load_scenario(ROOT / 'config' / f'{name}.yaml')
    result = simulate(scenario)
    robot = scenario.controller.robot
    params = scenario.controller.controller.collidability
    paper = replace(params, gradient='paper')
    data = robot.create_data()
    traj = scenario.controller.controller.trajectory.build(result.x_d[0])
    cosines, ratios = [], []
    for k in range(result.ticks):
        kin = robot.ellipsoid_kinematics(data, result.q[k])
        J = pin.getFrameJacobian(robot.model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        xdot_d = traj.sample(result.t_s[k])[1]
        obstacles = SphereObstacles(
            result.obstacle_p_W[k], result.obstacle_v_W[k], result.obstacle_radius_m
        )
        motion = primary_motion(J[:3], J[3:], xdot_d)
        exact = collidability(kin, obstacles, motion, params)
        approx = collidability(kin, obstacles, motion, paper)
        ne, na = np.linalg.norm(exact.gradient), np.linalg.norm(approx.gradient)
        if ne > 1e-9 and na > 1e-9:
            cosines.append(float(exact.gradient @ approx.gradient / (ne * na)))
            ratios.append(float(na / ne))
    c = np.array(cosines)
    return {
        'ticks_active': len(c),
        'cosine_median': float(np.median(c)),
        'cosine_p10': float(np.percentile(c, 10)),
        'cosine_min': float(c.min()),
        'share_cosine_above_0.9': float(np.mean(c > 0.9)),
        'norm_ratio_median': float(np.median(ratios)),
    }


def main() -> None:
    results = {name: agreement(name) for name in ('paper_kinematic', 'paper_dynamic')}
    (ROOT / 'bench' / 'results_gradient.json').write_text(json.dumps(results, indent=2) + '\n')
    keys = list(next(iter(results.values())))
    print('| scenario | ' + ' | '.join(keys) + ' |')
    print('|---|' + '---|' * len(keys))
    for name, row in results.items():
        print(f'| {name} | ' + ' | '.join(f'{row[k]:.3g}' for k in keys) + ' |')


if __name__ == '__main__':
    main()
