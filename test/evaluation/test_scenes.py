"""Scene sampling: seeded by (seed, k) alone, starts within limits and clear, aiming hits."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest
from sweep_helpers import write_base_with_safety, write_sweep
import yaml

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.laws.safety import SafetyConfig
from collidability_ros.core.measures.conventional import clearances
from collidability_ros.core.measures.self_collision import (
    ellipsoid_pair_distances,
    self_collision_pairs,
)
from collidability_ros.core.model.geometry import geometry_of
from collidability_ros.evaluation.runner import RunKey, build_scenario, planned_runs, run_one
from collidability_ros.evaluation.scenes import (
    base_scenario,
    load_sweep,
    sample_scene,
    scene_rng,
)


@pytest.fixture(scope='module')
def spec(tmp_path_factory):
    return load_sweep(write_sweep(tmp_path_factory.mktemp('sweep')))


def test_scene_generator_is_the_kth_spawned_child():
    children = np.random.SeedSequence(7).spawn(5)
    for k in range(5):
        expected = np.random.default_rng(children[k]).random(4)
        assert np.array_equal(scene_rng(7, k).random(4), expected)


def test_scene_depends_only_on_seed_and_index(spec):
    first = sample_scene(spec, 3, 4)
    sample_scene(spec, 3, 9)  # another scene in between changes nothing
    assert sample_scene(spec, 3, 4) == first
    assert sample_scene(spec, 3, 5) != first
    assert sample_scene(spec, 4, 4) != first


@settings(max_examples=15)
@given(seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10_000))
def test_start_within_limits_clear_and_away_from_singularity(spec, seed, index):
    scene = sample_scene(spec, seed, index)
    robot = base_scenario(spec.base[0]).controller.robot
    q0 = np.array(scene.q0)
    x0 = robot.positions(q0)
    assert np.all(x0 >= robot.limits.lower_rad + spec.joint_margin_rad)
    assert np.all(x0 <= robot.limits.upper_rad - spec.joint_margin_rad)
    data = robot.create_data()
    kin = robot.ellipsoid_kinematics(data, q0)
    assert np.min(clearances(kin, scene.obstacles).distance_m) >= spec.clearance_min_m
    pairs = self_collision_pairs(robot.model, robot.ellipsoids)  # the paper arm has no SRDF
    assert np.min(ellipsoid_pair_distances(kin, pairs)[0]) >= spec.self_clearance_min_m
    J = pin.getFrameJacobian(robot.model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    assert np.sqrt(np.linalg.det(J @ J.T)) >= spec.manipulability_min
    n = len(scene.radius_m)
    assert spec.obstacle_count.low <= n <= spec.obstacle_count.high
    speeds = np.linalg.norm(np.array(scene.v_WO), axis=1)
    assert np.all(speeds >= spec.obstacle_speed_m_s.low - 1e-12)
    assert np.all(speeds <= spec.obstacle_speed_m_s.high + 1e-12)
    assert np.allclose(np.array(scene.v_WO)[:, 2], 0.0)  # horizontal
    length = np.linalg.norm(scene.path_m)
    assert spec.path_length_m.low - 1e-12 <= length <= spec.path_length_m.high + 1e-12


def test_both_laws_follow_the_same_segment_in_the_same_time(spec):
    scene = sample_scene(spec, 0, 1)
    start = np.zeros(3)
    ends = []
    for law in ('kinematic', 'dynamic'):
        trajectory = scene.trajectory(law).build(start)
        x_end, xdot_end, _ = trajectory.sample(scene.path_duration_s)
        ends.append(x_end)
        assert np.allclose(xdot_end, 0.0)
    assert np.allclose(ends[0], scene.path_m) and np.allclose(ends[1], scene.path_m)


def test_aim_with_zero_miss_collides_without_avoidance(tmp_path):
    spec = load_sweep(
        write_sweep(
            tmp_path,
            obstacles={'count': 1, 'miss_distance_m': 0.0, 'radius_m': 0.2, 'speed_m_s': 0.5},
        )
    )
    collided = [
        run_one(spec, 0, RunKey(k, 'kinematic', 'none', 1.0))['collided'] for k in range(6)
    ]
    assert np.mean(collided) > 0.0


def test_scenario_of_a_run_keeps_the_base_gains_and_takes_the_scene(spec):
    scene = sample_scene(spec, 0, 2)
    scenario = build_scenario(spec, scene, RunKey(2, 'dynamic', 'conventional', 2.0))
    base = base_scenario(spec.base_for('dynamic'))
    cfg, base_cfg = scenario.controller.controller, base.controller.controller
    assert cfg.measure == 'conventional'
    assert cfg.alpha_measure == 2.0 * base_cfg.alpha_measure
    assert cfg.dynamic == base_cfg.dynamic
    assert np.array_equal(scenario.plant.q0, scene.q0)
    assert scenario.plant.duration_s == scene.duration_s
    assert np.array_equal(scenario.tracker.scripted.p_WO, np.array(scene.p_WO))
    for label, transition in (('collidability', 'paper'), ('collidability_smooth', 'smooth')):
        run = build_scenario(spec, scene, RunKey(2, 'kinematic', label, 1.0))
        params = run.controller.controller.collidability
        assert run.controller.controller.measure == 'collidability'
        assert params.transition == transition


START = {
    'manipulability_min': 0.5,
    'clearance_min_m': 0.3,
    'joint_margin_rad': 0.4,
    'self_clearance_min_m': 0.0,
    'task_speed_max_fraction': 0.5,
    'task_torque_max_fraction': 0.6,
    'max_draws': 500,
}


def test_paths_of_sampled_scenes_are_feasible_for_both_laws(tmp_path):
    # Paths up to 2 m/s on the 4 m arm: 7 of the first 10 raw draws of seed 2 fail a path
    # check, and without the checks scene 0 scales its task with either law (the issue 11
    # pilot lost the task: 0.57 m median tracking error).
    spec = load_sweep(
        write_sweep(
            tmp_path,
            start=START,
            path={'direction': 'horizontal', 'length_m': [1.0, 2.0], 'duration_s': [1.0, 1.5]},
        )
    )
    for k in range(3):
        for law, bound in (
            ('kinematic', 'max_joint_speed_ratio'),
            ('dynamic', 'max_joint_torque_ratio'),
        ):
            row = run_one(spec, 2, RunKey(k, law, 'none', 1.0))
            assert row['status'] == 'ok', row['error']
            assert row['min_task_scale'] == 1.0, (k, law)
            assert row['max_tracking_error_m'] < 0.01, (k, law)
            assert row[bound] < 1.0, (k, law)
            assert not row['max_joint_limit_excess_rad'] > 0.0, (k, law)


@pytest.mark.parametrize('fraction', ['task_speed_max_fraction', 'task_torque_max_fraction'])
def test_paths_beyond_the_speed_or_torque_fraction_are_redrawn_as_limit(tmp_path, fraction):
    # The paper's scene needs 45 % of the speed and 75 % of the torque bound: 1e-3 rejects all.
    start = {'manipulability_min': 0.0, 'max_draws': 4, fraction: 1e-3}
    spec = load_sweep(write_sweep(tmp_path, start=start))
    with pytest.raises(ConfigError, match="'limit': 4"):
        sample_scene(spec, 0, 0)
    assert sample_scene(dataclasses.replace(spec, **{fraction: None}), 0, 0)


def test_spheres_are_aimed_at_the_named_links_only(tmp_path):
    spec = load_sweep(
        write_sweep(tmp_path, obstacles={'count': 2, 'aim_links': ['link2', 'link4']})
    )
    aimed = {link for k in range(8) for link in sample_scene(spec, 1, k).aim_link}
    assert aimed == {1, 3}
    bad = dataclasses.replace(spec, aim_links=('link2', 'gripper'))
    with pytest.raises(ConfigError, match='sweep.obstacles.aim_links'):
        sample_scene(bad, 1, 0)


@pytest.mark.parametrize(
    'change',
    [
        {'measures': ['collidability', 'cheap']},
        {'laws': ['quasistatic']},
        {'alpha_factors': [1.0, -2.0]},
        {'obstacles': {'count': [0, 2]}},
        {'obstacles': {'aim_time_fraction': [0.5, 1.5]}},
        {'obstacles': {'radius_m': [0.3, 0.1]}},
        {'obstacles': {'aim_links': []}},
        {'obstacles': {'aim_links': ['link1', 'link1']}},
        {'start': {'task_speed_max_fraction': -0.5}},
        {'start': {'task_torque_max_fraction': 0}},
        {'start': {'geometry_self_clearance_min_m': -0.01}},
        {'parameter': {'redundancy_controller': {'alpha_collidability': 2.0}}},
        {'parameters': {'redundancy_controler': {'alpha_collidability': 2.0}}},
        {'parameters': {'redundancy_controller': [1.0]}},
    ],
)
def test_invalid_sweep_files_are_rejected(tmp_path, change):
    with pytest.raises(ConfigError, match=f"'sweep.{next(iter(change))}"):
        load_sweep(write_sweep(tmp_path, **change))


_UR5_SWEEP = Path(__file__).resolve().parents[2] / 'config' / 'sweeps' / 'ur5.yaml'


def _real_self_clearance(spec, scene) -> float:
    """The start's self-clearance on the metrics' geometry (hulls, SRDF pairs) [m]."""
    geometry = geometry_of(base_scenario(spec.base[0]).plant.robot)
    return float(np.min(geometry.self_clearances(geometry.placements(np.array(scene.q0)))))


def test_starts_in_self_collision_on_the_real_geometry_are_redrawn():
    """UR5 scene 53 drew a start whose hulls overlap; with the check its start is clear."""
    spec = load_sweep(_UR5_SWEEP)
    assert spec.geometry_self_clearance_min_m == 0.0
    unchecked = sample_scene(dataclasses.replace(spec, geometry_self_clearance_min_m=None), 0, 53)
    assert _real_self_clearance(spec, unchecked) < 0.0  # what the check is for
    checked = sample_scene(spec, 0, 53)
    assert _real_self_clearance(spec, checked) >= 0.0
    assert checked.redraws['collision'] > unchecked.redraws['collision']
    # A start that passes is the same scene with or without the check.
    assert sample_scene(spec, 0, 0) == sample_scene(
        dataclasses.replace(spec, geometry_self_clearance_min_m=None), 0, 0
    )


@settings(max_examples=5, deadline=None)
@given(index=st.integers(0, 10_000), level=st.floats(0.0, 0.01))
def test_every_start_keeps_the_real_self_clearance_asked(index, level):
    spec = dataclasses.replace(load_sweep(_UR5_SWEEP), geometry_self_clearance_min_m=level)
    assert _real_self_clearance(spec, sample_scene(spec, 1, index)) >= level


def test_impossible_start_conditions_name_the_sweep(tmp_path):
    path = write_sweep(tmp_path, start={'manipulability_min': 1e6, 'max_draws': 3})
    spec = load_sweep(path)
    with pytest.raises(ConfigError, match='sweep.start'):
        sample_scene(spec, 0, 0)
    assert dataclasses.replace(spec, manipulability_min=0.0)  # the rest is valid


def test_torque_check_needs_the_same_arm_in_both_base_files(tmp_path):
    sweep = write_sweep(tmp_path, start={'task_torque_max_fraction': 0.6})
    spec = load_sweep(sweep)
    panda = (Path(__file__).resolve().parents[2] / 'config' / 'panda_dynamic.yaml').resolve()
    other = dataclasses.replace(spec, base=(spec.base[0], panda))
    with pytest.raises(ConfigError, match='sweep.base.dynamic'):
        sample_scene(other, 0, 0)


def test_safe_labels_turn_the_filter_on_and_the_others_off(tmp_path):
    # A base file with its own filter settings: _safe labels take them, the others none.
    base = write_base_with_safety(tmp_path, margin_m=0.03, gain_per_s=7.0)
    spec = load_sweep(write_sweep(tmp_path, base={'kinematic': str(base)}, laws=['kinematic']))
    assert base_scenario(base).controller.controller.safety is not None
    scene = sample_scene(spec, 0, 0)
    safe = ('collidability_safe', 'conventional_safe', 'none_safe', 'collidability_smooth_safe')
    for label in safe:
        cfg = build_scenario(spec, scene, RunKey(0, 'kinematic', label, 1.0)).controller.controller
        assert cfg.safety == SafetyConfig(margin_m=0.03, gain_per_s=7.0), label
        assert cfg.measure == label.split('_')[0]
    for label in ('collidability', 'conventional', 'none', 'collidability_smooth'):
        cfg = build_scenario(spec, scene, RunKey(0, 'kinematic', label, 1.0)).controller.controller
        assert cfg.safety is None, label
    smooth = build_scenario(spec, scene, RunKey(0, 'kinematic', 'collidability_smooth_safe', 1.0))
    assert smooth.controller.controller.collidability.transition == 'smooth'


def test_sweep_parameters_apply_over_every_base_file_and_bad_ones_name_the_sweep_key(tmp_path):
    # The filter's gain of a sweep's own (config/sweeps/filter_gain/): over the base file's.
    base = write_base_with_safety(tmp_path, margin_m=0.03, gain_per_s=7.0)
    gain = {'redundancy_controller': {'safety.gain_per_s': 2.0}}
    kinematic = {'base': {'kinematic': str(base)}, 'laws': ['kinematic']}
    plain = load_sweep(write_sweep(tmp_path, **kinematic))
    spec = load_sweep(write_sweep(tmp_path, **kinematic, parameters=gain))
    assert spec.parameters == gain and plain.parameters == {}
    scene = sample_scene(spec, 0, 0)
    assert scene == sample_scene(plain, 0, 0)  # a controller setting: the same scenes
    for s, expected in ((spec, 2.0), (plain, 7.0)):
        run = build_scenario(s, scene, RunKey(0, 'kinematic', 'collidability_safe', 1.0))
        assert run.controller.controller.safety == SafetyConfig(margin_m=0.03, gain_per_s=expected)
    gain['redundancy_controller']['safety.gain_per_s'] = -1.0
    bad = write_sweep(tmp_path, **kinematic, parameters=gain)
    with pytest.raises(ConfigError) as err:
        load_sweep(bad)
    assert err.value.name == 'sweep.parameters.redundancy_controller.safety.gain_per_s'
    assert err.value.value == -1.0 and str(bad) in str(err.value)


def test_safe_label_on_a_base_file_without_a_filter_gets_the_defaults(spec):
    assert base_scenario(spec.base_for('dynamic')).controller.controller.safety is None
    scene = sample_scene(spec, 0, 0)
    cfg = build_scenario(spec, scene, RunKey(0, 'dynamic', 'conventional_safe', 2.0))
    assert cfg.controller.controller.safety == SafetyConfig()
    assert cfg.controller.controller.measure == 'conventional'
    base = base_scenario(spec.base_for('dynamic')).controller.controller
    assert cfg.controller.controller.alpha_measure == 2.0 * base.alpha_measure


def test_gain_free_labels_run_once_and_neo_only_with_the_kinematic_law(tmp_path):
    measures = ['collidability', 'none', 'none_safe', 'collidability_safe', 'neo']
    spec = load_sweep(write_sweep(tmp_path, measures=measures, alpha_factors=[0.5, 1.0, 2.0]))
    runs = planned_runs(spec, 2)
    count = {}
    for key in runs:
        count[(key.law, key.measure)] = count.get((key.law, key.measure), 0) + 1
    for law in ('kinematic', 'dynamic'):
        assert count[(law, 'collidability')] == count[(law, 'collidability_safe')] == 6
        assert count[(law, 'none')] == count[(law, 'none_safe')] == 2
    assert count[('kinematic', 'neo')] == 2 and ('dynamic', 'neo') not in count
    assert all(k.alpha_factor == 1.0 for k in runs if k.measure in ('none', 'none_safe', 'neo'))


def test_a_sweep_file_can_extend_another(tmp_path):
    parent = write_sweep(tmp_path)
    child = tmp_path / 'sub' / 'effort.yaml'
    child.parent.mkdir()
    child.write_text(
        yaml.safe_dump(
            {
                'sweep': {
                    'extends': '../sweep.yaml',
                    'laws': ['kinematic'],
                    'alpha_factors': [0.5, 2.0],
                    'obstacles': {'count': [1, 1]},
                }
            }
        )
    )
    a, b = load_sweep(parent), load_sweep(child)
    assert b.name == 'effort' and b.laws == ('kinematic',) and b.alpha_factors == (0.5, 2.0)
    assert b.base_for('kinematic') == a.base_for('kinematic')
    assert b.obstacle_count.high == 1 and b.obstacle_radius_m == a.obstacle_radius_m
    assert b.path_length_m == a.path_length_m and b.joint_margin_rad == a.joint_margin_rad
    # The manifest identity is the merged document: a change of the parent is a new sweep.
    assert b.raw['sweep']['obstacles']['radius_m'] == [0.15, 0.3]


def test_a_cycle_of_extends_is_rejected(tmp_path):
    path = write_sweep(tmp_path, extends='sweep.yaml')
    with pytest.raises(ConfigError, match='sweep.extends'):
        load_sweep(path)


SWEEPS = sorted((Path(__file__).resolve().parents[2] / 'config' / 'sweeps').glob('*.yaml'))


@pytest.mark.parametrize('path', SWEEPS, ids=[p.stem for p in SWEEPS])
def test_shipped_sweep_files_load_and_effort_curves_span_16x_with_and_without_the_filter(path):
    spec = load_sweep(path)
    assert all(f.is_file() for f in spec.base)
    if path.stem.endswith('_effort'):
        factors = np.array(spec.alpha_factors)
        assert spec.laws == ('kinematic',)
        assert factors.max() / factors.min() >= 16.0
        assert np.allclose(np.diff(np.log(factors)), np.log(factors[1] / factors[0]))
        for m in ('none', 'collidability', 'conventional'):
            assert m in spec.measures and f'{m}_safe' in spec.measures
