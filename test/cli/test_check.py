"""collidability_check as a user runs it: a subprocess on a parameter file, its table and status.

The shipped Panda file passes its static checks and a short judged run; broken copies of it (a
mesh found nowhere, a start past a joint limit, a start with the hand below the plane) give the
one-line error (status 2) or the failing row (status 1); the UR5 without its SRDF is the warning
of a term that pushes with nothing to avoid. What the rows report is the judge's
(evaluation/judge.py, tested in test/evaluation/test_judge.py); the expected facts here come
from the URDF's text (its <limit> tags) and from the broken input itself.
"""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

from collidability_ros.cli.check import main
from collidability_ros.evaluation.judge import example_robot_data_share

CONFIG = Path(__file__).resolve().parents[2] / 'config'
PANDA = CONFIG / 'panda_kinematic.yaml'
PANDA_URDF = (
    example_robot_data_share() / 'example-robot-data/robots/panda_description/urdf/panda.urdf'
)
STATIC = (
    'files',
    'joints',
    'ellipsoids',
    'start: limits',
    'start: spheres',
    'start: plane (meshes)',
    'start: plane (ellipsoids)',
    'start: self-collision',
    'null space at the start',
)


def _check(*args: str) -> tuple[int, dict[str, tuple[str, str]], str]:
    """(exit status, {check: (result, detail)} of the printed table, stderr)."""
    done = subprocess.run(
        [sys.executable, '-m', 'collidability_ros.cli.check', *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    rows = {}
    for line in done.stdout.splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) == 3 and cells[0] not in ('check', '---'):
            rows[cells[0]] = (cells[1], cells[2])
    return done.returncode, rows, done.stderr


def _broken(tmp_path: Path, change) -> Path:
    """A copy of the Panda file with ``change(controller, plant)`` applied to its sections."""
    document = yaml.safe_load(PANDA.read_text())
    change(
        document['redundancy_controller']['ros__parameters'],
        document['simulated_plant']['ros__parameters'],
    )
    path = tmp_path / 'my_robot.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


def _urdf_limit(joint: str, side: str) -> float:
    for element in ET.parse(PANDA_URDF).getroot().iter('joint'):
        if element.get('name') == joint:
            return float(element.find('limit').get(side))
    raise KeyError(joint)


def test_a_shipped_file_passes_its_static_checks():
    status, rows, err = _check(str(PANDA), '--no-run')
    assert status == 0, err
    assert tuple(rows) == STATIC
    assert {result for result, _ in rows.values()} == {'ok'}, rows
    # 7 arm joints free, the two fingers locked (the named robot's preset).
    joints = rows['joints'][1]
    assert joints.startswith('7 free') and 'panda_finger_joint2 = 0' in joints


def test_a_short_run_is_judged_on_the_meshes():
    status, rows, err = _check(
        str(PANDA), '--measures', 'collidability', '--duration-s', '0.3', '--no-filter'
    )
    assert status == 0, err
    result, detail = rows['run: collidability']
    assert result == 'ok' and detail.startswith('clear by'), detail
    assert [name for name in rows if name.startswith('run')] == ['run: collidability']


def test_a_mesh_found_nowhere_is_one_line_naming_it(tmp_path):
    missing = 'package://missing_description/meshes/link9.stl'
    text = PANDA_URDF.read_text().replace(
        'package://example-robot-data/robots/panda_description/meshes/collision/link4.stl',
        missing,
    )
    assert missing in text
    (tmp_path / 'panda.urdf').write_text(text)

    def change(controller, plant):
        for section in (controller, plant):
            section['robot'].update(
                urdf='panda.urdf',
                ee_frame='panda_hand_tcp',
                locked_joints={'names': ['panda_finger_joint1'], 'positions_rad': [0.0]},
            )

    status, rows, err = _check(str(_broken(tmp_path, change)), '--no-run')
    assert status == 2 and rows == {}
    assert len(err.strip().splitlines()) == 1, err
    assert missing in err and 'robot.package_dirs' in err


def test_a_start_past_a_joint_limit_is_the_failing_row(tmp_path):
    upper = _urdf_limit('panda_joint4', 'upper')  # -0.0698 in panda.urdf

    def change(controller, plant):
        plant['initial_position_rad'][3] = upper + 0.2

    status, rows, err = _check(str(_broken(tmp_path, change)))
    assert status == 1, err
    result, detail = rows['start: limits']
    assert result == 'FAIL' and 'panda_joint4' in detail and 'upper' in detail, detail
    assert '0.2 rad past' in detail
    # Nothing is run on a start that is already wrong.
    assert rows['runs'][0] == 'FAIL' and not any(name.startswith('run:') for name in rows)


def test_a_start_below_the_plane_fails_on_the_meshes_and_the_ellipsoids(tmp_path):
    def change(controller, plant):
        # Shoulder pitched forward, elbow straightened: the hand below the base plane z = 0.
        plant['initial_position_rad'] = [0.0, 1.76, 0.0, -0.1, 0.0, 1.0, 0.0]

    status, rows, err = _check(str(_broken(tmp_path, change)), '--no-run')
    assert status == 1, err
    assert rows['start: plane (meshes)'][0] == 'FAIL'
    assert 'panda_hand' in rows['start: plane (meshes)'][1]
    assert rows['start: plane (ellipsoids)'][0] == 'FAIL'
    assert rows['start: limits'][0] == 'ok'


def test_a_term_that_pushes_with_nothing_to_avoid_is_warned_about(tmp_path):
    """The UR5 by URDF path, so without its SRDF: every non-adjacent pair of the compact wrist.

    The self-collision term then pushes from the start on; --strict makes the warning fail.
    """
    document = yaml.safe_load((CONFIG / 'ur5_kinematic.yaml').read_text())
    urdf = example_robot_data_share() / 'example-robot-data/robots/ur_description/urdf'
    for node in ('redundancy_controller', 'simulated_plant'):
        robot = document[node]['ros__parameters']['robot']
        robot.update(urdf=str(urdf / 'ur5_robot.urdf'), ee_frame='tool0')
    path = tmp_path / 'ur5_without_srdf.yaml'
    path.write_text(yaml.safe_dump(document))
    status, rows, err = _check(str(path), '--no-run', '--strict')
    assert status == 1, err
    result, detail = rows['null space at the start']
    assert result == 'warn' and 'self-collision already pushes' in detail, detail
    assert rows['files'][1].endswith('collision meshes found') and 'SRDF none' in rows['files'][1]
    assert [row for row, (r, _) in rows.items() if r != 'ok'] == ['null space at the start']


@pytest.mark.parametrize(
    'args', [['no_such_file.yaml'], [str(PANDA), '--duration-s', '-1']], ids=['file', 'duration']
)
def test_bad_arguments_are_status_2(args, capsys):
    """In process (the subprocess cases above show the same status reaches the shell)."""
    try:
        status = main([*args, '--no-run'])
    except SystemExit as exit_:  # argparse's own errors
        status = exit_.code
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ''
    # One error line (argparse's usage lines before it), no traceback.
    assert captured.err.strip().splitlines()[-1].startswith('collidability_check: error: ')
    assert 'Traceback' not in captured.err
