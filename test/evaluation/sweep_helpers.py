"""A small, fast sweep file for the evaluation tests (short paths, the paper arm)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
import subprocess
import sys

import yaml

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def write_sweep(tmp_path: Path, **changes) -> Path:
    """A sweep file in tmp_path; keyword arguments replace entries of ``sweep.obstacles``."""
    obstacles = {
        'count': [1, 2],
        'radius_m': [0.15, 0.3],
        'speed_m_s': [0.3, 1.0],
        'direction': 'horizontal',
        'aim_time_fraction': [0.3, 0.9],
        'miss_distance_m': [0.0, 0.5],
    }
    obstacles.update(changes.pop('obstacles', {}))
    sweep = {
        'name': 'test_arm',
        'base': {
            'kinematic': str(CONFIG / 'paper_kinematic.yaml'),
            'dynamic': str(CONFIG / 'paper_dynamic.yaml'),
        },
        'laws': ['kinematic', 'dynamic'],
        'measures': ['collidability', 'conventional', 'none'],
        'alpha_factors': [1.0],
        'tail_s': 0.05,
        'start': {
            'manipulability_min': 0.5,
            'clearance_min_m': 0.05,
            'joint_margin_rad': 0.1,
            'self_clearance_min_m': 0.0,
            'max_draws': 500,
        },
        'path': {'direction': 'horizontal', 'length_m': [0.2, 0.4], 'duration_s': [0.2, 0.3]},
        'obstacles': obstacles,
    }
    sweep.update(changes)
    path = tmp_path / 'sweep.yaml'
    path.write_text(yaml.safe_dump({'sweep': sweep}))
    return path


def write_panda_sweep(tmp_path: Path, **changes) -> Path:
    """A short Panda sweep (kinematic law; the shipped file's start and spheres, 0.5 s paths)."""
    panda = yaml.safe_load((CONFIG / 'sweeps' / 'panda.yaml').read_text())['sweep']
    sweep = {
        'base': {'kinematic': str(CONFIG / 'panda_kinematic.yaml')},
        'laws': ['kinematic'],
        'measures': ['none', 'neo'],
        'tail_s': 0.05,
        'start': panda['start'],
        'path': {'direction': 'sphere', 'length_m': [0.05, 0.08], 'duration_s': [0.4, 0.5]},
        'obstacles': panda['obstacles'],
    }
    sweep['obstacles'] = {**sweep['obstacles'], **changes.pop('obstacles', {})}
    sweep.update(changes)
    path = tmp_path / 'panda_sweep.yaml'
    path.write_text(yaml.safe_dump({'sweep': {'name': 'test_panda', **sweep}}))
    return path


def write_base_with_safety(tmp_path: Path, law: str = 'kinematic', **safety) -> Path:
    """The paper arm's base file of ``law`` with ``safety.enabled: true`` and ``safety``."""
    document = yaml.safe_load((CONFIG / f'paper_{law}.yaml').read_text())
    params = document['redundancy_controller']['ros__parameters']
    params['safety'] = {'enabled': True, **safety}
    path = tmp_path / f'paper_{law}_safe.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


_HOLD = """
import sys
from collidability_ros.evaluation.out_lock import writing
with writing(sys.argv[1]):
    print('held', flush=True)
    sys.stdin.read()
"""


@contextmanager
def directory_held(directory: Path) -> Iterator[subprocess.Popen]:
    """Another process holding ``directory``'s sweep lock for the block (out_lock.py).

    It prints its line only once it holds the lock, then waits on its stdin: no sleep orders
    the two processes. It ends (exit status 0 checked) when the block does.
    """
    holder = subprocess.Popen(
        [sys.executable, '-c', _HOLD, str(directory)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        if holder.stdout.readline().strip() != 'held':
            raise RuntimeError(f'the lock holder did not take {directory}')
        yield holder
    finally:
        holder.communicate('')
    if holder.returncode != 0:
        raise RuntimeError(f'the lock holder ended with {holder.returncode}')
