"""The core is ROS-free: no module under collidability_ros/core imports ROS, messages or DDS."""

import ast
from pathlib import Path
import subprocess
import sys

import collidability_ros.core as core

FORBIDDEN = {
    'rclpy',
    'sensor_msgs',
    'geometry_msgs',
    'visualization_msgs',
    'std_msgs',
    'rosgraph_msgs',
    'diagnostic_msgs',
    'builtin_interfaces',
    'cyclonedds',
    'rosbags',
    'mcap',
}
CORE_DIR = Path(core.__file__).parent


def imported_roots(path: Path) -> set[str]:
    # A relative import may climb to the core itself, not above it.
    depth = len(path.parent.relative_to(CORE_DIR).parts)
    roots = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            roots |= {alias.name.split('.')[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split('.')[0])
        elif isinstance(node, ast.ImportFrom) and node.level > depth + 1:
            roots.add('collidability_ros (outside core)')
    return roots


def test_no_forbidden_import_statement_in_core():
    offenders = {
        str(p.relative_to(CORE_DIR)): sorted(imported_roots(p) & FORBIDDEN)
        for p in CORE_DIR.rglob('*.py')
        if imported_roots(p) & FORBIDDEN
    }
    assert offenders == {}


def package_imports(path: Path) -> set[str]:
    modules = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules.add(node.module)
        elif isinstance(node, ast.Import):
            modules |= {alias.name for alias in node.names}
    return {m for m in modules if m.split('.')[0] == 'collidability_ros'}


def test_core_does_not_reach_outside_itself():
    for path in CORE_DIR.rglob('*.py'):
        assert 'collidability_ros (outside core)' not in imported_roots(path), path
        outside = {m for m in package_imports(path) if not m.startswith('collidability_ros.core')}
        assert outside == set(), path


def test_importing_the_core_loads_no_ros_module():
    code = (
        'import sys, collidability_ros.core, collidability_ros.core.simulation.simulator; '
        f'print(sorted(m for m in sys.modules if m.split(".")[0] in {sorted(FORBIDDEN)!r}))'
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == '[]'
