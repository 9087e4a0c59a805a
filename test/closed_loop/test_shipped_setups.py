"""Closed loop on every shipped real-arm setup, judged by the package's evaluation/judge.py.

Each parameter file (Panda, UR5, Kinova; kinematic and dynamic law) is simulated in process
with measure 'none', 'collidability' and 'conventional'. The judge, which loads the URDF,
its meshes and its limits itself, checks that:

- with 'none' the sphere hits the robot's real meshes (the scene is meaningful);
- with either measure nothing hits, no joint leaves its URDF range, the commanded velocity
  (kinematic law) or torque and velocity (dynamic law) stay within the URDF limits, the plant
  clamps nothing, no moving mesh goes below the base plane z = 0 and no enabled pair of
  links touches;
- the run's own real-geometry metrics agree with the judge's: sphere clearance and collision,
  joint-limit excess, and the plane and self clearances on the metric's own plane and pair set.

The judge takes its files from the parameter file as ``collidability_check`` does
(evaluation/judged_setup.py); that they are the named robots' files in example-robot-data, with
the fingers locked, is checked against a table written out here. Its plane is z = 0 whatever
the file's (the UR5's sits 10 cm below).
Cost: 20 runs of 3 s simulated at 1 kHz, about one minute of CPU (measured: 62 s); the plane
and self comparisons add about 2 s.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.core.simulation.simulator import simulate
from collidability_ros.evaluation.judge import Judge, example_robot_data_share
from collidability_ros.evaluation.judged_setup import JudgedSetup, judged_setup

CONFIG = Path(__file__).resolve().parents[2] / 'config'
SETUPS = tuple(
    f'{robot}_{law}' for robot in ('panda', 'ur5', 'kinova') for law in ('kinematic', 'dynamic')
)
AVOIDING = ('collidability', 'conventional')

# The named robots' files inside example-robot-data, and what each setup holds fixed.
ROBOTS = {
    'panda': (
        'panda_description/urdf/panda.urdf',
        'panda_description/srdf/panda.srdf',
        {'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0},
    ),
    'ur5': ('ur_description/urdf/ur5_robot.urdf', 'ur_description/srdf/ur5.srdf', {}),
    'kinova': ('kinova_description/robots/kinova.urdf', 'kinova_description/srdf/kinova.srdf', {}),
}


def _document(setup: str) -> dict:
    return yaml.safe_load((CONFIG / f'{setup}.yaml').read_text())


_SETUPS: dict[str, JudgedSetup] = {}
_JUDGES: dict[str, Judge] = {}
_RUNS: dict[tuple[str, str], tuple] = {}


def _setup(setup: str, scenario=None) -> JudgedSetup:
    """The judge's files, locked joints and spheres, read from the file as the CLI reads them.

    From ``scenario`` (the file loaded with overrides that judged_setup does not read: the
    measure, the filter) when given, so that a run's own load serves.
    """
    if setup not in _SETUPS:
        path = CONFIG / f'{setup}.yaml'
        values = (scenario if scenario is not None else load_scenario(path)).values
        _SETUPS[setup] = judged_setup(values, path)
    return _SETUPS[setup]


def _spheres(setup: str):
    return _setup(setup).spheres


def _judge(setup: str) -> Judge:
    """The judge of the setup's robot, against the base plane z = 0 (one per robot)."""
    robot = setup.split('_')[0]
    if robot not in _JUDGES:
        found = _setup(setup)
        _JUDGES[robot] = Judge(
            found.urdf_path,
            found.srdf_path,
            found.package_dirs,
            found.locked,
            gravity_m_s2=found.gravity_m_s2,
        )
    return _JUDGES[robot]


def _run(setup: str, measure: str, safety: bool = False):
    """(RunResult, its metrics, the judge's verdict), computed once per setup and measure.

    ``safety``: with the file's safety filter (every shipped real-arm file turns it on); off,
    the measure alone (the paper's law).
    """
    key = (setup, measure, safety)
    if key not in _RUNS:
        overrides = {'measure': measure, 'safety.enabled': safety}
        scenario = load_scenario(CONFIG / f'{setup}.yaml', {'redundancy_controller': overrides})
        _setup(setup, scenario)
        result = simulate(scenario)
        verdict = _judge(setup).judge(result, _spheres(setup))
        _RUNS[key] = (result, compute_metrics(result), verdict)
    return _RUNS[key]


@pytest.mark.parametrize('setup', SETUPS)
def test_the_file_is_what_it_claims(setup):
    """Gravity on, a keep-out plane and self-collision on, the URDF's limits (none given)."""
    document = _document(setup)
    controller = document['redundancy_controller']['ros__parameters']
    plant = document['simulated_plant']['ros__parameters']
    for section in (controller, plant):
        assert section['robot']['gravity_m_s2'][2] < -9.0
    assert controller['plane']['enabled'] and controller['self_collision']['enabled']
    assert controller.get('joint_limits', {}).get('enabled', True)
    assert 'velocity_limit_rad_s' not in controller.get('kinematic', {})
    assert 'torque_limit_nm' not in controller.get('dynamic', {})
    assert 'velocity_limit_rad_s' not in plant and 'torque_limit_nm' not in plant
    assert controller['law'] == setup.split('_')[1]


@pytest.mark.parametrize('setup', SETUPS)
def test_the_arm_moves_only_its_free_joints(setup):
    """The run's joints are the URDF's moving joints minus the locked ones, in any order."""
    result, _, _ = _run(setup, 'collidability')
    judge = _judge(setup)
    free = set(judge.limits) - set(judge.locked)
    assert set(result.info.joint_names) == free
    assert result.q.shape[1] == len(free)


@pytest.mark.parametrize('setup', SETUPS)
def test_without_a_measure_the_sphere_hits_the_real_meshes(setup):
    _, _, verdict = _run(setup, 'none')
    assert verdict.collided, verdict


@pytest.mark.parametrize('measure', AVOIDING)
@pytest.mark.parametrize('setup', SETUPS)
def test_both_measures_avoid_within_every_limit(setup, measure):
    _, _, verdict = _run(setup, measure)
    assert verdict.problems() == [], verdict
    # The end-effector task is kept: the sphere is avoided in the null space. Measured: at most
    # 1.5e-4 m (kinematic law) and 1.8e-3 m (dynamic law, its start's transient, the same with
    # either measure); the bounds 3-4x above.
    result, metrics, _ = _run(setup, measure)
    assert metrics.max_tracking_error_m < {'kinematic': 5e-4, 'dynamic': 6e-3}[result.info.law]


@pytest.mark.parametrize('measure', ('none', 'collidability'))
@pytest.mark.parametrize('setup', SETUPS)
def test_with_the_safety_filter_nothing_hits_even_without_a_measure(setup, measure):
    """The files' own filter: clear of the meshes within every limit, never infeasible."""
    document = _document(setup)['redundancy_controller']['ros__parameters']
    assert document['safety']['enabled']
    result, metrics, verdict = _run(setup, measure, safety=True)
    assert verdict.problems() == [], verdict
    assert metrics.safety_infeasible_ticks == 0
    # It had something to do: without it the same scene collides ('none') or comes close.
    assert metrics.safety_active_ticks > 0 or measure == 'collidability'
    # What the filter keeps is the margin on the hulls, which contain the meshes.
    margin = load_scenario(CONFIG / f'{setup}.yaml').controller.controller.safety.margin_m
    assert verdict.min_clearance_m >= margin - 2e-3
    # The task gives way only as much as it must: without a measure the filter alone moves the
    # arm off the path (up to 8 cm on the Kinova, measured); with one, little is left to it.
    assert metrics.max_tracking_error_m < (0.05 if measure == 'collidability' else 0.12)


@pytest.mark.parametrize('measure', ('none', *AVOIDING))
@pytest.mark.parametrize('setup', SETUPS)
def test_reported_real_geometry_metrics_match_the_judge(setup, measure):
    """min_clearance_m and collided describe the robot's meshes, as the judge measures them."""
    _, metrics, verdict = _run(setup, measure)
    values = metrics.as_dict()
    # The judge evaluates the meshes at the closest approaches only (convex hulls elsewhere):
    # its minimum can be a little above the run's, never below it.
    assert values['min_clearance_m'] <= verdict.min_clearance_m + 1e-6
    assert values['min_clearance_m'] >= verdict.min_clearance_m - 2e-3
    assert values['collided'] == verdict.collided
    assert values['max_joint_limit_excess_rad'] <= max(verdict.max_position_excess_rad, 1e-9)


_PAIRS: dict[str, list[tuple[int, int]]] = {}


def _metric_pairs(setup: str) -> list[tuple[int, int]]:
    """The pairs min_self_clearance_m is taken over: the enabled pairs of the file's SRDF.

    The file's ``robot.srdf`` (relative to the file: the Kinova's own) if it sets one, else the
    named robot's in example-robot-data; adjacent links kept, as the metric keeps them.
    """
    if setup not in _PAIRS:
        robot = _document(setup)['simulated_plant']['ros__parameters']['robot']
        root = example_robot_data_share() / 'example-robot-data' / 'robots'
        named = root / ROBOTS[setup.split('_')[0]][1]
        srdf = CONFIG / robot['srdf'] if robot.get('srdf') else named
        _PAIRS[setup] = _judge(setup).enabled_pairs(srdf)
    return _PAIRS[setup]


@pytest.mark.parametrize('measure', ('none', *AVOIDING))
@pytest.mark.parametrize('setup', SETUPS)
def test_reported_plane_and_self_clearance_match_the_judge(setup, measure):
    """min_plane_clearance_m and min_self_clearance_m, against the judge on the same sets.

    Plane: every moving object against the plane the file configures (the UR5's sits below the
    mounting surface; the verdict's own check is against z = 0). The metric takes every tick,
    the judge every 10th and every tick around its smallest sample: the metric is never above
    the judge, and equal to it when the minimum lies there (so in these scenes).

    Self: the verdict leaves adjacent links out (MoveIt's rule), the metric keeps every pair the
    SRDF enables (README: the UR5's metric is below the verdict for that reason), so the judge
    is asked for the metric's pair set. Both take convex hulls; the judge's ticks (every 20th)
    are a subset of the metric's (every 10th, and around its minimum): the metric is never
    above the judge, and below it by at most what the clearance changes within a stride.
    """
    result, metrics, verdict = _run(setup, measure)
    values = metrics.as_dict()
    judge = _judge(setup)
    plane = _document(setup)['redundancy_controller']['ros__parameters']['plane']
    judged_plane = judge.min_plane_clearance(result, plane['normal'], plane['offset_m'])
    assert values['min_plane_clearance_m'] <= judged_plane + 1e-9
    assert values['min_plane_clearance_m'] >= judged_plane - 1e-6
    if plane['offset_m'] == 0.0 and plane['normal'] == [0.0, 0.0, 1.0]:
        assert judged_plane == pytest.approx(verdict.min_plane_clearance_m, abs=1e-3)
    pairs = _metric_pairs(setup)
    judged_self = judge.min_pair_clearance(result, pairs)
    assert values['min_self_clearance_m'] <= judged_self + 1e-6
    assert values['min_self_clearance_m'] >= judged_self - 2e-3
    assert values['self_collided'] == (judged_self <= 0.0)
    # The verdict's pairs (adjacent links left out) are among them: it is never closer.
    assert set(judge.self_pairs) <= set(pairs)
    assert verdict.min_self_clearance_m >= judged_self - 1e-6


def test_the_joint_limits_hold_where_the_papers_gain_would_cross_them():
    """The Panda with the paper's obstacle gain (-0.4): joint 2 stays inside its range.

    The same run without the joint-limit bounds takes it well past, so the bounds are exercised.
    """
    judge, spheres = _judge('panda_kinematic'), _spheres('panda_kinematic')
    verdicts = {}
    for enabled in (True, False):
        scenario = load_scenario(
            CONFIG / 'panda_kinematic.yaml',
            {
                'redundancy_controller': {
                    'alpha_measure': -0.4,
                    'joint_limits.enabled': enabled,
                    # the law's bounds alone: the filter's joint-limit rows would hold it too
                    'safety.joint_limits': False,
                }
            },
        )
        verdicts[enabled] = judge.judge(simulate(scenario), spheres)
    assert verdicts[False].max_position_excess_rad > 0.05
    assert verdicts[False].worst_position_joint == 'panda_joint2'
    assert verdicts[True].problems() == [], verdicts[True]


@pytest.mark.parametrize('setup', SETUPS)
def test_the_judge_reads_the_named_robots_files(setup):
    """The URDF, SRDF and locked joints the judge took from the file are the named robot's."""
    found = _setup(setup)
    urdf, srdf, locked = ROBOTS[setup.split('_')[0]]
    root = example_robot_data_share() / 'example-robot-data' / 'robots'
    assert found.urdf_path == root / urdf
    # The Kinova files name their own SRDF (config/kinova.srdf), the others the named robot's.
    assert found.srdf_path == (
        CONFIG / 'kinova.srdf' if setup.startswith('kinova') else root / srdf
    )
    assert dict(found.locked) == locked
    assert all(path.is_file() for path in found.meshes.values()) and len(found.meshes) >= 7
