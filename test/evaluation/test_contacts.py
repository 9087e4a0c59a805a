"""Where a run's spheres hit (collidability_ros/evaluation/contacts.py), and its summary.

The retreat margin is checked against what it claims: the rate of the object-sphere distance
under the fastest retreat within the bounds, by central differences of coal distances through
``pin.integrate``; the fixed base has no retreat at all. The contacts of a run are checked on a
box of known size on a sample manipulator, where the first contact and the depth are
analytic. Locating a sweep's collided runs in worker processes gives the rows of locating them
in this one.
"""

from __future__ import annotations

import csv
import json
from types import SimpleNamespace

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest
from sweep_helpers import write_sweep

from collidability_ros.core.model.geometry import RobotGeometry
from collidability_ros.evaluation.analysis import format_markdown, summarise
from collidability_ros.evaluation.contacts import (
    CONTACTS_FILE,
    retreat_margin,
    run_contacts,
    sweep_contacts,
)
from collidability_ros.evaluation.runner import (
    MANIFEST_FILE,
    RESULTS_FILE,
    read_rows,
    source_version,
)
from collidability_ros.evaluation.scenes import load_sweep

BOX_HALF_M = np.array([0.05, 0.04, 0.03])
PER_SPHERE = "(('s0', 0.2), ('s1', -0.01))"


def box_arm() -> RobotGeometry:
    """Pinocchio's sample manipulator with a box on its fourth joint and one on the universe."""
    model = pin.buildSampleModelManipulator()
    geom_model = pin.GeometryModel()
    frame = model.getFrameId('elbow_body')
    on_joint = pin.GeometryObject(
        'box',
        model.frames[frame].parentJoint,
        frame,
        pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])),
        coal.Box(*(2 * BOX_HALF_M)),
    )
    base = pin.GeometryObject('base', 0, 0, pin.SE3.Identity(), coal.Box(0.2, 0.2, 0.1))
    geom_model.addGeometryObject(on_joint)
    geom_model.addGeometryObject(base)
    return RobotGeometry.from_models(model, geom_model)


def distance(geometry: RobotGeometry, i: int, q: np.ndarray, p_WO, radius_m: float) -> float:
    placements = geometry.placements(q)
    return float(geometry.obstacle_clearances(placements, p_WO, [radius_m])[i, 0])


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-1.5, 1.5), min_size=6, max_size=6),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3),
)
def test_the_margin_is_the_distance_rate_of_the_fastest_retreat(q_list, offset, v_list):
    geometry = box_arm()
    model = geometry.model
    q = np.array(q_list)
    data = model.createData()
    placement = geometry.placements(q)[0]
    # A sphere 5-15 cm off the box, in the direction ``offset``.
    direction = np.array(offset) + np.array([1e-3, 0.0, 0.0])
    direction /= np.linalg.norm(direction)
    p_WO = placement.translation + (0.15 + 0.05 * direction[0]) * direction
    v_WO, radius = np.array(v_list), 0.02
    v_max = np.linspace(0.5, 1.5, model.nv)
    margin = retreat_margin(geometry, data, 0, q, p_WO, v_WO, radius, v_max)
    # The retreat: each joint at its bound, in the direction that increases the distance.
    h = 1e-6
    grad = np.array(
        [
            (
                distance(geometry, 0, pin.integrate(model, q, h * e), p_WO, radius)
                - distance(geometry, 0, pin.integrate(model, q, -h * e), p_WO, radius)
            )
            / (2 * h)
            for e in np.eye(model.nv)
        ]
    )
    v = np.sign(grad) * v_max
    d0 = distance(geometry, 0, q, p_WO, radius)
    ahead = distance(geometry, 0, pin.integrate(model, q, h * v), p_WO + h * v_WO, radius)
    behind = distance(geometry, 0, pin.integrate(model, q, -h * v), p_WO - h * v_WO, radius)
    assert d0 > 0.0
    assert margin == pytest.approx((ahead - behind) / (2 * h), abs=1e-5)


def test_the_fixed_base_cannot_retreat_from_an_approaching_sphere():
    geometry = box_arm()
    data = geometry.model.createData()
    q = pin.neutral(geometry.model)
    p_WO = np.array([0.4, 0.0, 0.0])
    toward = np.array([-0.2, 0.0, 0.0])
    margin = retreat_margin(geometry, data, 1, q, p_WO, toward, 0.05, np.full(6, 10.0))
    assert margin == pytest.approx(-0.2)
    away = retreat_margin(geometry, data, 1, q, p_WO, -toward, 0.05, np.full(6, 10.0))
    assert away == pytest.approx(0.2)


def test_a_sphere_through_a_still_box_is_found_with_its_time_and_depth():
    geometry = box_arm()
    model = geometry.model
    q = np.full(model.nv, 0.3)
    centre = geometry.placements(q)[0]
    # Along the box's own x axis, from 0.3 m out, through its centre, at 0.1 m/s.
    axis = centre.rotation[:, 0]
    t = np.arange(0.0, 6.0, 0.01)
    start = centre.translation + 0.3 * axis
    p = start[None, :] - 0.1 * t[:, None] * axis[None, :]
    radius = 0.02
    result = SimpleNamespace(
        t_s=t,
        q=np.tile(q, (len(t), 1)),
        obstacle_p_W=p[:, None, :],
        obstacle_radius_m=np.array([radius]),
    )
    found = run_contacts(result, geometry, np.full(model.nv, 1.0), stride=1)
    assert [(c.object_name, c.obstacle) for c in found] == [('box', 0)]
    (contact,) = found
    # First contact: the centre within half-length + radius of the box centre.
    t_contact = (0.3 - BOX_HALF_M[0] - radius) / 0.1
    assert t_contact < contact.t_s <= t_contact + 0.01 + 1e-9
    # Deepest: the centre at the box centre, inside by the smallest half-extent plus radius.
    assert contact.depth_m == pytest.approx(-(BOX_HALF_M.min() + radius), abs=1e-6)
    assert contact.link_name == 'elbow_body'


def test_the_summary_splits_collisions_into_outrun_and_avoidable(tmp_path):
    rows, contacts = [], []
    for k in range(10):
        for measure, collided in (('none', k < 6), ('none_safe', k < 2)):
            rows.append(
                {
                    'scene': k, 'law': 'kinematic', 'measure': measure, 'alpha_factor': 1.0,
                    'status': 'ok', 'error': '', 'collided': str(collided), 'redraws': 0,
                    'torque_norm_integral': 1.0, 'nullspace_speed_integral': 1.0,
                    'joint_speed_integral': 1.0, 'max_joint_speed_ratio': 0.5,
                    'max_joint_torque_ratio': 0.5, 'max_tracking_error_m': 0.0,
                    'min_task_scale': 1.0, 'min_clearance_after_start_m': -0.01,
                }
            )  # fmt: skip
            if collided:
                # The filtered runs are hit on the base only; 'none' also on the hand.
                hits = [('base_0', 'base', -1.0)] + (
                    [('hand_0', 'hand', 2.0)] if measure == 'none' else []
                )
                for obj, link, margin in hits:
                    contacts.append(
                        {
                            'scene': k, 'law': 'kinematic', 'measure': measure,
                            'alpha_factor': 1.0, 'object': obj, 'link': link, 'obstacle': 0,
                            'depth_m': -0.01, 't_s': 1.0, 'retreat_margin_m_s': margin,
                            # The first files held the per-sphere metric: its smallest.
                            'run_min_clearance_m': -0.01 if k % 2 else PER_SPHERE,
                        }
                    )  # fmt: skip
    for name, table in ((RESULTS_FILE, rows), (CONTACTS_FILE, contacts)):
        with (tmp_path / name).open('w', newline='') as f:
            writer = csv.DictWriter(f, sorted({c for r in table for c in r}))
            writer.writeheader()
            writer.writerows(table)
    c = summarise(tmp_path)['kinematic']['contacts']
    assert c['none_safe']['outrun_only_runs'] == 2 and c['none_safe']['avoidable_runs'] == 0
    assert c['none_safe']['avoidable_collision_rate'] == 0.0
    assert c['none']['avoidable_runs'] == 6
    assert c['none']['avoidable_collision_rate'] == pytest.approx(0.6)
    assert c['none']['links_hit'] == {'base': 6, 'hand': 6}
    assert c['none']['rerun_clearance_mismatch_m_max'] == pytest.approx(0.0)
    assert '| none_safe | 2 | 2 | 2 | 0 | 0.0 % |' in format_markdown(summarise(tmp_path))


def test_two_workers_locate_the_same_contacts_as_one_and_a_second_call_adds_none(tmp_path):
    spec = load_sweep(write_sweep(tmp_path))
    # Runs marked collided whether they are or not: each gets its rows, an empty one if none.
    rows = [
        {'scene': k, 'law': 'kinematic', 'measure': 'none', 'alpha_factor': 1.0,
         'status': 'ok', 'collided': 'True'}
        for k in range(4)
    ]  # fmt: skip
    found = {}
    for workers in (1, 2):
        out = tmp_path / f'workers_{workers}'
        out.mkdir()
        with (out / RESULTS_FILE).open('w', newline='') as f:
            writer = csv.DictWriter(f, list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        sweep_contacts(spec, out, seed=3, workers=workers)
        found[workers] = read_rows(out / CONTACTS_FILE)
        sweep_contacts(spec, out, seed=3, workers=workers)
        assert read_rows(out / CONTACTS_FILE) == found[workers]
    assert {r['scene'] for r in found[1]} == {'0', '1', '2', '3'}
    key = lambda r: tuple(sorted(r.items()))  # noqa: E731
    assert sorted(found[2], key=key) == sorted(found[1], key=key)


def test_a_call_that_locates_contacts_records_its_commit(tmp_path):
    """``contacts_commits`` in sweep.json: the versions that added located contacts."""
    spec = load_sweep(write_sweep(tmp_path))
    row = {'scene': 0, 'law': 'kinematic', 'measure': 'none', 'alpha_factor': 1.0,
           'status': 'ok', 'collided': 'True'}  # fmt: skip
    with (tmp_path / RESULTS_FILE).open('w', newline='') as f:
        writer = csv.DictWriter(f, list(row))
        writer.writeheader()
        writer.writerow(row)
    manifest = tmp_path / MANIFEST_FILE
    manifest.write_text(json.dumps({'commits': [{'commit': 'another', 'modified': False}]}))
    sweep_contacts(spec, tmp_path, seed=3)
    recorded = json.loads(manifest.read_text())
    assert recorded['contacts_commits'] == [source_version()]
    assert recorded['commits'] == [{'commit': 'another', 'modified': False}]
    # Nothing left to locate: a second call records nothing.
    manifest.write_text(json.dumps({'commits': []}))
    sweep_contacts(spec, tmp_path, seed=3)
    assert 'contacts_commits' not in json.loads(manifest.read_text())
