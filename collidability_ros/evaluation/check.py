"""``collidability_check``'s checks of a parameter file: static ones at the start, then runs.

Each check is one :class:`CheckRow` (``ok``, ``warn`` or ``FAIL``, and a line saying what was
found). The geometry, the limits and every run's outcome are the judge's
(:mod:`.judge`, on the URDF's meshes and ``<limit>`` tags, read by its own code;
:mod:`.judged_setup` finds the files); the controller is asked only for what it is checked
against: which joints it moves, its link ellipsoids, its start configuration and, at the start,
what each of its null-space terms pushes.

Static checks (:func:`static_checks`):

- ``files``: the URDF, the SRDF and every collision mesh found;
- ``joints``: the free and the locked joints; the controller's and the plant's free joints are
  the URDF's moving joints minus the locked ones; each has a ``<limit>``;
- ``ellipsoids``: each link ellipsoid's volume against the convex hulls of the meshes it covers,
  and whether every hull vertex lies inside some ellipsoid;
- ``start: limits``, ``start: spheres``, ``start: plane (meshes)``, ``start: plane
  (ellipsoids)``, ``start: self-collision``: the start pose inside the URDF's limits, clear of
  the spheres, of the keep-out plane on the meshes and on the link ellipsoids, and of
  self-collision on the meshes;
- ``null space at the start``: the null-space joint speed ``|N alpha_i grad_i|`` [rad/s] of each
  term at the start; the plane or self-collision term pushing there, with nothing moving
  towards it, is a warning (it pushes for ever: the UR5 and Kinova traps, docs/check.md).

Runs (:func:`run_checks`): each measure with the in-process simulator on the file's scene, the
law alone and, where the file turns it on, with the safety filter; judged on the meshes. The
law alone with measure ``none`` should collide (else the scene tests nothing: a warning) and
break nothing else; every other run should have no problem (:meth:`.judge.Verdict.problems`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
import math
from pathlib import Path

import numpy as np

from ..core.config.scenario import Scenario, load_scenario
from ..core.control.controller import RedundancyController
from ..core.laws.task import compute_task_state
from ..core.simulation.metrics import compute_metrics
from ..core.simulation.simulator import simulate
from .judged_setup import JudgedSetup

__all__ = [
    'OK',
    'WARN',
    'FAIL',
    'CheckRow',
    'static_checks',
    'run_checks',
    'format_table',
    'exit_status',
    'PUSH_RAD_S',
]

OK, WARN, FAIL = 'ok', 'warn', 'FAIL'
#: A term's null-space joint speed [rad/s] at the start above which it is said to push.
PUSH_RAD_S = 0.01
# A hull vertex with a normalised ellipsoid radius up to this is inside (rounding of the fit).
_INSIDE = 1.0 + 1e-6


@dataclass(frozen=True)
class CheckRow:
    """One line of the table: what was checked, ``ok`` / ``warn`` / ``FAIL``, what was found."""

    check: str
    status: str
    detail: str


def _start_angles(scenario: Scenario) -> dict[str, float]:
    robot = scenario.plant.robot
    return dict(zip(robot.joint_names, robot.positions(scenario.plant.q0).tolist(), strict=True))


def _files(setup: JudgedSetup) -> CheckRow:
    srdf = setup.srdf_path if setup.srdf_path is not None else 'none (every pair checked)'
    return CheckRow(
        'files',
        OK,
        f'URDF {setup.urdf_path}; SRDF {srdf}; {len(setup.meshes)} collision meshes found',
    )


def _joints(scenario: Scenario, setup: JudgedSetup) -> CheckRow:
    judge = setup.judge
    free = [n for n in judge.model.names[1:] if n not in setup.locked]
    locked = ', '.join(f'{n} = {v:g}' for n, v in setup.locked.items()) or 'none'
    for who, robot in (('controller', scenario.controller.robot), ('plant', scenario.plant.robot)):
        if set(robot.joint_names) != set(free):
            return CheckRow(
                'joints',
                FAIL,
                f'the {who} moves {list(robot.joint_names)}; the URDF minus the locked joints '
                f'({locked}) is {free}',
            )
    missing = [n for n in free if n not in judge.limits]
    if missing:
        return CheckRow('joints', FAIL, f'no <limit> in the URDF for {missing}')
    return CheckRow('joints', OK, f'{len(free)} free: {", ".join(free)}; locked: {locked}')


def _ellipsoid_frames(scenario: Scenario, setup: JudgedSetup, angles):
    """Each controller ellipsoid as (name, centre [m], unit axis, a, b) in the world."""
    out = []
    for ell in scenario.controller.robot.ellipsoids:
        M = setup.judge.frame_placement(angles, ell.frame)
        out.append((ell.name, M.act(ell.p_LC), M.rotation @ ell.axis_L, ell.a, ell.b))
    return out


def _normalised_radius(points: np.ndarray, centre, axis, a: float, b: float) -> np.ndarray:
    d = points - centre
    s = d @ axis
    r2 = np.maximum(np.einsum('ij,ij->i', d, d) - s * s, 0.0)
    return np.sqrt(s * s / a**2 + r2 / b**2)


def _ellipsoids(scenario: Scenario, setup: JudgedSetup, angles) -> CheckRow:
    judge = setup.judge
    try:
        placed = _ellipsoid_frames(scenario, setup, angles)
    except KeyError as err:
        return CheckRow('ellipsoids', FAIL, f'ellipsoid frame {err} is not a frame of the URDF')
    if not placed:
        return CheckRow('ellipsoids', FAIL, 'the controller has no link ellipsoid')
    volumes = judge.hull_volumes_m3()
    names = judge.object_names
    covered = {i: 0.0 for i in range(len(placed))}
    outside = []
    for k in judge.plane_geometry:  # the moving objects
        p_W = judge.hull_vertices_W(angles, k)
        radii = np.array([_normalised_radius(p_W, *e[1:]) for e in placed])  # (E, m)
        inside = radii <= _INSIDE
        covered[int(np.argmax(inside.sum(axis=1)))] += volumes[k]
        loose = ~inside.any(axis=0)
        if loose.any():
            outside.append(f'{names[k]} ({loose.mean():.0%} of its hull vertices)')
    ratios = {}
    for i, (name, _, _, a, b) in enumerate(placed):
        if covered[i] > 0.0:
            ratios[name] = 4.0 / 3.0 * math.pi * a * b * b / covered[i]
    head = f'{len(placed)} for {len(judge.plane_geometry)} moving collision objects'
    if ratios:
        low, high = min(ratios, key=ratios.get), max(ratios, key=ratios.get)
        span = f'{ratios[low]:.2g}x ({low})'
        if high != low:
            span += f' to {ratios[high]:.2g}x ({high})'
        head += f'; volume {span} the convex hulls they cover'
    if outside:
        return CheckRow(
            'ellipsoids', WARN, f'{head}; outside every ellipsoid: ' + ', '.join(outside)
        )
    return CheckRow('ellipsoids', OK, f'{head}; every hull vertex inside one')


def _start_limits(setup: JudgedSetup, angles) -> CheckRow:
    limits = setup.judge.limits
    worst, closest = None, None
    for name, value in angles.items():
        lim = limits.get(name)
        if lim is None or lim.continuous:
            continue
        for bound, side, over in (
            (lim.upper, 'upper', value - lim.upper),
            (lim.lower, 'lower', lim.lower - value),
        ):
            if over > 0.0 and (worst is None or over > worst[0]):
                worst = (over, name, value, side, bound)
            if closest is None or -over < closest[0]:
                closest = (-over, name, side)
    if worst is not None:
        over, name, value, side, bound = worst
        return CheckRow(
            'start: limits',
            FAIL,
            f'{name} at {value:.4g} rad is {over:.4g} rad past its URDF {side} limit {bound:.4g}',
        )
    detail = 'every joint inside its URDF range'
    if closest is not None:
        detail += f' (closest: {closest[1]}, {closest[0]:.3g} rad from its {closest[2]} limit)'
    return CheckRow('start: limits', OK, detail)


def _start_spheres(setup: JudgedSetup, angles) -> CheckRow:
    if not setup.spheres:
        return CheckRow('start: spheres', WARN, 'no scripted sphere: no run tests avoidance')
    judge = setup.judge
    d = judge.sphere_clearances(
        angles, [s.at(0.0) for s in setup.spheres], [s.radius_m for s in setup.spheres]
    )
    k, j = (int(i) for i in np.unravel_index(np.argmin(d), d.shape))
    where = f'{judge.object_names[k]} to {setup.spheres[j].name}'
    if d[k, j] <= 0.0:
        return CheckRow('start: spheres', FAIL, f'already in contact: {where}')
    return CheckRow('start: spheres', OK, f'closest: {where}, {d[k, j]:.3f} m')


def _start_plane(scenario: Scenario, setup: JudgedSetup, angles) -> list[CheckRow]:
    if setup.plane is None:
        return [CheckRow('start: plane', OK, 'no keep-out plane in the file')]
    judge = setup.judge
    normal, offset = setup.plane
    where = f'the plane n = {np.round(normal, 3).tolist()}, offset {offset:g} m'
    rows = []
    meshes = judge.plane_clearances(angles)
    k = min(meshes, key=meshes.get)
    if meshes[k] < 0.0:
        below = [judge.object_names[i] for i, d in meshes.items() if d < 0.0]
        rows.append(
            CheckRow(
                'start: plane (meshes)',
                FAIL,
                f'{", ".join(below)} below {where} (lowest {judge.object_names[k]}, '
                f'{-meshes[k]:.3f} m)',
            )
        )
    else:
        rows.append(
            CheckRow(
                'start: plane (meshes)',
                OK,
                f'lowest: {judge.object_names[k]}, {meshes[k]:.3f} m above {where}',
            )
        )
    clearances = {}
    for name, centre, axis, a, b in _ellipsoid_frames(scenario, setup, angles):
        c = float(normal @ axis)
        clearances[name] = (
            float(normal @ centre) - offset - math.sqrt(a * a * c * c + b * b * (1.0 - c * c))
        )
    low = min(clearances, key=clearances.get)
    if clearances[low] < 0.0:
        crossing = [n for n, d in clearances.items() if d < 0.0]
        rows.append(
            CheckRow(
                'start: plane (ellipsoids)',
                FAIL,
                f'{", ".join(crossing)} cross {where} ({low} {-clearances[low]:.3f} m through)',
            )
        )
    else:
        rows.append(
            CheckRow('start: plane (ellipsoids)', OK, f'lowest: {low}, {clearances[low]:.3f} m')
        )
    return rows


def _start_self(setup: JudgedSetup, angles) -> CheckRow:
    distance, touching = setup.judge.self_clearance(angles)
    pairs = len(setup.judge.self_pairs)
    if touching:
        return CheckRow('start: self-collision', FAIL, 'the meshes of an enabled pair touch')
    return CheckRow(
        'start: self-collision',
        OK,
        f'{pairs} enabled pairs (adjacent links left out), the closest {distance:.3f} m apart',
    )


def _null_space_pushes(scenario: Scenario) -> CheckRow:
    """The null-space speed of each of the controller's terms at the start [rad/s]."""
    robot, cfg = scenario.controller.robot, scenario.controller.controller
    q0, v0 = scenario.plant.q0, scenario.plant.v0
    # The law's own terms; the safety filter acts after them and is left out.
    law = RedundancyController(robot, replace(cfg, safety=None))
    out = law.step(0.0, q0, v0, scenario.tracker.scripted)
    J = compute_task_state(robot.model, robot.create_data(), q0, v0, robot.ee_frame_id, False).J
    N = np.eye(J.shape[1]) - np.linalg.pinv(J) @ J
    terms = {
        f'measure ({cfg.measure})': cfg.alpha_measure * out.measure.gradient,
        'manipulability': cfg.alpha_manipulability * out.manipulability.gradient,
    }
    if out.plane is not None:
        terms['plane'] = cfg.alpha_plane * out.plane.gradient
    if out.self_collision is not None:
        terms['self-collision'] = cfg.alpha_self_collision * out.self_collision.gradient
    terms['joint limits'] = out.g - sum(terms.values())
    speeds = {name: float(np.linalg.norm(N @ g)) for name, g in terms.items()}
    listed = ', '.join(f'{name} {speed:.2g}' for name, speed in speeds.items()) + ' rad/s'
    pushing = [n for n in ('plane', 'self-collision') if speeds.get(n, 0.0) > PUSH_RAD_S]
    if pushing:
        return CheckRow(
            'null space at the start',
            WARN,
            f'{listed}: {" and ".join(pushing)} already pushes at the start, with nothing '
            'moving towards it (a term that pushes for ever: docs/check.md)',
        )
    return CheckRow('null space at the start', OK, listed)


def static_checks(scenario: Scenario, setup: JudgedSetup) -> list[CheckRow]:
    """The checks before any run (see the module docstring), in the table's order."""
    rows = [_files(setup), _joints(scenario, setup)]
    if rows[-1].status == FAIL:
        return rows  # the judge's and the controller's joints differ: nothing else is sound
    angles = _start_angles(scenario)
    ellipsoids = _ellipsoids(scenario, setup, angles)
    rows += [ellipsoids, _start_limits(setup, angles), _start_spheres(setup, angles)]
    if ellipsoids.status != FAIL:  # else an ellipsoid's frame is unknown to the URDF
        rows.extend(_start_plane(scenario, setup, angles))
    rows.append(_start_self(setup, angles))
    rows.append(_null_space_pushes(scenario))
    return rows


def _run_row(label: str, verdict, metrics, expect_collision: bool) -> CheckRow:
    problems = verdict.problems()
    clear = f'{verdict.min_clearance_m:.3f} m ({verdict.min_clearance_where})'
    facts = (
        [f'plane {verdict.min_plane_clearance_m:.3f} m']
        if verdict.min_plane_clearance_m < math.inf
        else []
    )
    facts.append(f'self {verdict.min_self_clearance_m:.3f} m')
    facts.append(f'tracking {metrics.max_tracking_error_m:.2g} m')
    if metrics.safety_infeasible_ticks:
        facts.append(f'filter infeasible on {metrics.safety_infeasible_ticks} ticks')
    if expect_collision:
        # Avoiding is not this run's job; the limits, the plane and the plant are.
        others = [line for line in problems if not line.startswith('collision')]
        if others:
            return CheckRow(label, FAIL, '; '.join(others + facts))
        if verdict.collided:
            return CheckRow(
                label, OK, f'collides, as a scene that tests avoidance should: {clear}'
            )
        return CheckRow(
            label, WARN, f'never touches the meshes ({clear}): the scene does not test avoidance'
        )
    if problems:
        return CheckRow(label, FAIL, '; '.join(problems + facts))
    return CheckRow(label, OK, f'clear by {clear}; ' + '; '.join(facts))


def run_checks(
    path: str | Path,
    setup: JudgedSetup,
    measures: Sequence[str] = ('none', 'collidability', 'conventional'),
    duration_s: float | None = None,
    safety: bool | None = None,
) -> list[CheckRow]:
    """Each measure's run on the file's scene, judged on the meshes (one row per run).

    Args:
        path: The parameter file.
        setup: Its judged setup.
        measures: The obstacle measures to run.
        duration_s: Simulated time [s] (None: the file's).
        safety: Also run with the safety filter: None where the file turns it on.
    """
    if not setup.spheres:
        return [CheckRow('runs', WARN, 'not run: no scripted sphere to avoid')]
    filters = [False] + ([True] if (setup.safety_enabled if safety is None else safety) else [])
    rows = []
    for filtered in filters:
        for measure in measures:
            overrides = {'measure': measure, 'safety.enabled': filtered}
            scenario = load_scenario(path, {'redundancy_controller': overrides})
            result = simulate(scenario, duration_s)
            verdict = setup.judge.judge(result, setup.spheres)
            label = f'run: {measure}' + (' + safety filter' if filtered else '')
            rows.append(
                _run_row(
                    label, verdict, compute_metrics(result), measure == 'none' and not filtered
                )
            )
    return rows


def format_table(rows: Sequence[CheckRow]) -> str:
    """A Markdown table, one row per check."""
    lines = ['| check | result | detail |', '|---|---|---|']
    for row in rows:
        lines.append(f'| {row.check} | {row.status} | {row.detail.replace("|", "/")} |')
    return '\n'.join(lines)


def exit_status(rows: Sequence[CheckRow], strict: bool = False) -> int:
    """1 if a check failed (or, ``strict``, warned), else 0."""
    bad = {FAIL, WARN} if strict else {FAIL}
    return int(any(row.status in bad for row in rows))
