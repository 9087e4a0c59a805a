"""A small, fast sweep file for the evaluation tests (short paths, the paper arm)."""

from __future__ import annotations

from pathlib import Path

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
