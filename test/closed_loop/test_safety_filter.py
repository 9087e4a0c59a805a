"""The safety filter in closed loop where the paper's law collides, judged on the URDF's meshes.

Two Panda scenes (kinematic law, the collidability measure, the shipped file's gains and
limits) in which the null space cannot carry link 4 out of a sphere's way: the law holds a
joint on one of its bounds for most of the run (joint 6 in the first scene, 453 of 731 ticks;
joint 2 in the second), and the sphere hits link 4 about 4 cm deep. The scenes were drawn by
the Panda sweep's sampler (``config/sweeps/panda.yaml``, seed 0, scenes 8 and 16) and are
written out here as parameters. The judge (evaluation/judge.py) loads the URDF, its
meshes and its limits itself and checks:

- the paper's law (filter off) hits the real meshes: the scene is meaningful;
- with the filter nothing hits, no joint leaves its range, no bound is broken, the plant
  clamps nothing, and the filter never reported infeasible;
- the end effector keeps to the path within a few centimetres (the task gives way where it
  must).

And one paper-arm scene (``config/sweeps/paper_arm.yaml``, seed 0, scene 24, kinematic law,
``collidability_safe``), rebuilt by the sweep's own sampler, in which the filter pushes link 3
away from the sphere and into link 1: without the self rows the judge finds the two links'
meshes in contact, with them it finds no self-collision and nothing else wrong.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
import tempfile

import numpy as np
import pytest
import yaml

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.laws.safety import SafetyConfig, SafetyFilter
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.core.simulation.simulator import simulate
from collidability_ros.evaluation.judge import Judge, Sphere, example_robot_data_share
from collidability_ros.evaluation.judged_setup import judged_setup
from collidability_ros.evaluation.runner import RunKey, build_scenario
from collidability_ros.evaluation.scenes import load_sweep, sample_scene

CONFIG = Path(__file__).resolve().parents[2] / 'config'

# (start configuration [rad], path [m], path time [s], run time [s], spheres: centre [m],
# velocity [m/s], radius [m]).
SCENES = {
    'sweep_scene_8': (
        [-0.675729991697513, -0.013877854392627231, 0.14927603945226808, -2.499449173360878,
         -0.012896001673099455, 1.7771184877956827, 0.9273342237700204],
        [0.25233323261007284, -0.17102402959656143, 0.010734643210188709],
        2.422838216841032,
        2.922838216841032,
        [
            ([0.4476495552624121, 0.19008978130610377, 0.6003287149081065],
             [0.0074326552272368385, -0.1978007275587103, 0.049764503610479766],
             0.08176848190337911),
            ([-0.18470777891755036, -0.31018544108701374, 0.541810580486925],
             [0.13585890347004445, 0.10967020765889726, 0.03981458985260802],
             0.0756535411471495),
        ],
    ),
    'sweep_scene_16': (
        [-1.2370290923903593, -1.2291898825716066, -1.3018976023034272, -0.30558776140780086,
         -1.4813289974014205, 0.7173395108616875, 0.6227934927760406],
        [-0.08682351209571468, 0.07147553537608294, 0.1855619966746161],
        2.7162320245983054,
        3.2162320245983054,
        [
            ([-0.48771564067010253, 0.3625247479512086, -0.04539280808574109],
             [0.14803806794546578, -0.07165133649094456, 0.23368948560243363],
             0.05096010910969741),
            ([-0.4154728789337105, 0.9379482034089065, 0.7274763523208941],
             [-0.04559800907695349, -0.12580029234922796, -0.02046776859238957],
             0.07176705831882463),
        ],
    ),
}  # fmt: skip

_JUDGE: list[Judge] = []
_RUNS: dict[tuple[str, bool], tuple] = {}


def _judge() -> Judge:
    if not _JUDGE:
        root = example_robot_data_share() / 'example-robot-data' / 'robots'
        _JUDGE.append(
            Judge(
                root / 'panda_description/urdf/panda.urdf',
                root / 'panda_description/srdf/panda.srdf',
                [example_robot_data_share()],
                {'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0},
                gravity_m_s2=(0.0, 0.0, -9.81),
            )
        )
    return _JUDGE[0]


def _run(name: str, safety: bool):
    key = (name, safety)
    if key not in _RUNS:
        q0, path, T, duration, spheres = SCENES[name]
        names = [f's{j}' for j in range(len(spheres))]
        document = yaml.safe_load((CONFIG / 'panda_kinematic.yaml').read_text())
        tracker = document['obstacle_tracker']['ros__parameters']
        tracker['obstacles'] = {'names': names}
        for j, (p, v, r) in zip(names, spheres, strict=True):
            tracker['obstacles'][j] = {'position_m': p, 'velocity_m_s': v, 'radius_m': r}
        controller = document['redundancy_controller']['ros__parameters']
        controller.update(measure='collidability', safety={'enabled': safety})
        controller['trajectory'].update(vector=[x / T for x in path], duration_s=T)
        plant = document['simulated_plant']['ros__parameters']
        plant.update(initial_position_rad=q0, duration_s=duration)
        with tempfile.TemporaryDirectory() as tmp:
            path_yaml = Path(tmp) / f'{name}.yaml'
            path_yaml.write_text(yaml.safe_dump(document))
            result = simulate(load_scenario(path_yaml))
        judged = [
            Sphere(j, np.array(p), np.array(v), r)
            for j, (p, v, r) in zip(names, spheres, strict=True)
        ]
        _RUNS[key] = (result, compute_metrics(result), _judge().judge(result, judged))
    return _RUNS[key]


@pytest.mark.parametrize('name', SCENES)
def test_the_paper_law_hits_the_meshes(name):
    result, _, verdict = _run(name, safety=False)
    assert verdict.collided, verdict
    assert result.safety_status.size == 0


@pytest.mark.parametrize('name', SCENES)
def test_the_filtered_law_keeps_clear_within_every_limit(name):
    result, metrics, verdict = _run(name, safety=True)
    assert verdict.problems() == [], verdict
    assert metrics.safety_infeasible_ticks == 0 and metrics.safety_active_ticks > 0
    assert metrics.max_tracking_error_m < 0.12
    # Tracking is given up only while the filter acts: the path's end is reached again.
    assert np.linalg.norm(result.x_d[-1] - result.x_e[-1]) < 0.01


@pytest.mark.parametrize('arm', ['panda', 'paper'])
def test_the_self_rows_cover_the_pairs_the_judge_counts(arm):
    """The filter's self pairs are the judge's self-collision pairs, by object name.

    (The UR5's and the Kinova's agree too; their judges take 1-12 s to load, so not here.)
    """
    path = CONFIG / f'{arm}_kinematic.yaml'
    scenario = load_scenario(path)
    filt = SafetyFilter(scenario.controller.robot, SafetyConfig())
    names, ids = filt.geometry.object_names, filt._self_object_ids
    ours = {frozenset((names[ids[a]], names[ids[b]])) for a, b in filt._self_pair_list}
    judge = _judge() if arm == 'panda' else judged_setup(scenario.values, path).judge
    object_names = judge.object_names
    theirs = {frozenset((object_names[a], object_names[b])) for a, b in judge.self_pairs}
    assert ours == theirs and len(ours) > 0


# The paper arm's scene 24: its links 1 and 3 meet about 1.55 s into the run without the self
# rows; the run is cut at 1.6 s (of 3.15 s) to keep the test short.
_SELF_SCENE, _SELF_DURATION_S = 24, 1.6
_SELF_RUNS: dict[object, tuple] = {}


def _self_run(self_rows: bool):
    if 'scene' not in _SELF_RUNS:
        spec = load_sweep(CONFIG / 'sweeps' / 'paper_arm.yaml')
        scene = sample_scene(spec, 0, _SELF_SCENE)
        key = RunKey(_SELF_SCENE, 'kinematic', 'collidability_safe', 1.0)
        scenario = build_scenario(spec, scene, key)
        judge = judged_setup(scenario.values, spec.base_for('kinematic')).judge
        _SELF_RUNS['scene'] = (scene, scenario, judge)
    if self_rows not in _SELF_RUNS:
        scene, scenario, judge = _SELF_RUNS['scene']
        controller = scenario.controller.controller
        safety = dataclasses.replace(
            controller.safety, self_collision=self_rows, joint_limits=self_rows
        )
        scenario = dataclasses.replace(
            scenario,
            controller=dataclasses.replace(
                scenario.controller, controller=dataclasses.replace(controller, safety=safety)
            ),
            plant=dataclasses.replace(scenario.plant, duration_s=_SELF_DURATION_S),
        )
        result = simulate(scenario)
        ob = scene.obstacles
        spheres = [
            Sphere(name, ob.p_WO[j], ob.v_WO[j], float(ob.radius[j]))
            for j, name in enumerate(ob.names)
        ]
        _SELF_RUNS[self_rows] = (result, judge.judge(result, spheres))
    return _SELF_RUNS[self_rows]


def test_without_the_self_rows_the_filter_pushes_link_3_into_link_1():
    _, verdict = _self_run(False)
    assert verdict.self_collided, verdict


def test_the_self_rows_keep_the_links_apart():
    result, verdict = _self_run(True)
    assert verdict.problems() == [], verdict
    assert verdict.min_self_clearance_m > 0.0
    assert result.safety_status.size == result.ticks
