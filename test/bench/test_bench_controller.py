"""bench/bench_controller.py: its floor replays the step's Pinocchio calls, and its output.

No timing is asserted: the floor must compute what the step computed (same placements,
Jacobians, M and N on the same model and state), and the JSON must have the fields the README
table is read from, with the ratios of its own medians.
"""

import importlib.util
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.control.controller import RedundancyController

BENCH = Path(__file__).resolve().parents[2] / 'bench'
# The script by its path (bench/ is not a package, nor on sys.path).
_spec = importlib.util.spec_from_file_location('bench_controller', BENCH / 'bench_controller.py')
bench_controller = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_controller)


@pytest.fixture(scope='module')
def paper_cases():
    return bench_controller.build_cases(('paper',))


def _stepped(case, v):
    robot, cfg, q0, obstacles = case
    controller = RedundancyController(robot, cfg)
    q = np.array(q0, dtype=float)
    controller.step(0.0, q, v, obstacles)
    return controller, q


@pytest.mark.parametrize('law', ['kinematic', 'dynamic'])
def test_floor_replays_the_step_calls_on_the_same_state(paper_cases, law):
    robot, cfg, q0, obstacles = case = paper_cases[f'paper/{law}/2']
    v = np.array([0.3, -0.2, 0.1, 0.4])
    controller, q = _stepped(case, v)
    traced = bench_controller.trace_pinocchio_calls(controller, q, v, obstacles, 1e-3)
    names = [name for name, _ in traced]
    first = 'computeAllTerms' if law == 'dynamic' else 'computeJointJacobiansTimeVariation'
    assert names[0] == first
    # The step asks Pinocchio for the end effector's frame Jacobian only (the ellipsoids' come
    # from data.J); the floor adds one getFrameJacobian per ellipsoid, as issue 12 defines it.
    assert names.count('getFrameJacobian') == 1
    assert names.count('getFrameJacobianTimeVariation') == 1
    plan = bench_controller.with_frame_jacobians(traced, robot)
    assert [name for name, _ in plan].count('getFrameJacobian') == len(robot.ellipsoids) + 1
    assert bench_controller.with_frame_jacobians(plan, robot) == plan

    floor_data = robot.create_data()
    bench_controller.floor_function(robot.model, floor_data, plan)(q, v)
    step_data = controller._data  # what the traced step left in the controller's data
    for frame_id in (robot.ee_frame_id, *robot.ellipsoid_frame_ids):
        np.testing.assert_allclose(floor_data.oMf[frame_id].np, step_data.oMf[frame_id].np)
        for data in (floor_data, step_data):
            pin.getFrameJacobian(robot.model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(
            pin.getFrameJacobian(robot.model, floor_data, frame_id, pin.LOCAL_WORLD_ALIGNED),
            pin.getFrameJacobian(robot.model, step_data, frame_id, pin.LOCAL_WORLD_ALIGNED),
        )
    if law == 'dynamic':
        np.testing.assert_allclose(floor_data.M, step_data.M)
        np.testing.assert_allclose(floor_data.nle, step_data.nle)
        separate = bench_controller.separate_dynamics_plan(plan)
        assert 'computeAllTerms' not in [name for name, _ in separate]
        other = robot.create_data()
        bench_controller.floor_function(robot.model, other, separate)(q, v)
        np.testing.assert_allclose(other.M, step_data.M, atol=1e-12)
        np.testing.assert_allclose(other.nle, step_data.nle, atol=1e-12)
    else:
        assert bench_controller.separate_dynamics_plan(plan) is None


def test_trace_rejects_a_call_on_another_state(paper_cases):
    robot = paper_cases['paper/kinematic/2'][0]

    class OtherState:
        """A step that runs kinematics at a configuration it was not given."""

        def __init__(self):
            self.robot = robot

        def step(self, t_s, q, v, obstacles):
            pin.forwardKinematics(robot.model, robot.create_data(), q + 0.1)

    q, v = np.zeros(4), np.ones(4)
    with pytest.raises(ValueError, match='neither q nor v'):
        bench_controller.trace_pinocchio_calls(OtherState(), q, v, None)
    assert bench_controller._is_pinocchio_function(pin.forwardKinematics)  # restored


def test_output_has_floor_and_cold_fields_and_their_ratios(tmp_path):
    out = tmp_path / 'results.json'
    args = ['--repeats', '12', '--warmup', '3', '--cold-repeats', '4', '--neo-repeats', '0']
    args += ['--no-first-use', '--cases', 'paper', '--output', str(out)]
    proc = subprocess.run(
        [sys.executable, str(BENCH / 'bench_controller.py'), *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads(out.read_text())
    assert results['repeats'] == 12 and results['cold_repeats'] == 4
    assert set(results['cases']) == {'paper/kinematic/2', 'paper/dynamic/2'}
    for name, r in results['cases'].items():
        assert r['n'] == 12 and r['floor']['n'] == 12 and r['cold']['n'] == 4
        assert r['cold']['floor']['n'] == 4 and r['cold']['sleep_s'] == 1e-3
        assert r['step_over_floor'] == pytest.approx(r['median_us'] / r['floor']['median_us'])
        assert r['cold_over_hot'] == pytest.approx(r['cold']['median_us'] / r['median_us'])
        assert r['cold_floor_over_hot_floor'] == pytest.approx(
            r['cold']['floor']['median_us'] / r['floor']['median_us']
        )
        assert r['floor']['in_loop_median_us'] > 0.0
        assert r['python_floor_over_floor'] == pytest.approx(
            r['floor']['python_median_us'] / r['floor']['median_us']
        )
        assert ('separate_dynamics_median_us' in r['floor']) == name.startswith('paper/dyn')
        assert sum(r['regions_last_step'].values()) == r['links'] * r['obstacles']
    table = proc.stdout.splitlines()
    assert table[1].split()[:5] == ['case', 'step/floor', 'py/floor', 'cold/hot', 'floor']
    assert any(line.startswith('paper/dynamic/2') for line in table)
