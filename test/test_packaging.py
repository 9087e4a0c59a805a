"""Packaging as a pip user and a ROS 2 user meet it: declared dependencies, then a real install.

Fast checks (always): setup.py's ``install_requires`` are requirements.txt's names with minimums
that constraints.txt's pins meet; every third-party import of the package (and of the tests)
has a rosdep key in package.xml or a documented ``pip-only:`` line there; every ROS message
package the code names is an ``exec_depend``.

Marked ``packaging`` (part of the suite; ``-m 'not packaging'`` skips it): the wheel, built from
this tree, is installed into a virtual environment of its own with pip resolving the
dependencies from the wheel's metadata only (``-c constraints.txt`` pins the versions; no
requirements file), then every console script starts and every installed share config loads
with the installed robot files (the nodes run from an install in scripts/ci_colcon.sh). The
environment is kept in ``.venv-pkgtest`` (``COLLIDABILITY_PKGTEST_VENV``) and rebuilt only when
constraints.txt or setup.py change (a hash, as scripts/setup_env.sh does); the wheel itself is
rebuilt and reinstalled on every run.
"""

from __future__ import annotations

import ast
import hashlib
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import domain_ids
from packaging.requirements import Requirement
from packaging.version import Version
import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = 'collidability_ros'

# Import name -> rosdep key (ros/rosdistro: rosdep/base.yaml, rosdep/python.yaml and
# jazzy/distribution.yaml for the ROS packages pinocchio and coal).
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'pinocchio': 'pinocchio',
    'coal': 'coal',
    'numba': 'python3-numba',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'PIL': 'python3-pil',
    'rosbags': 'python3-rosbags-pip',
    'rclpy': 'rclpy',
    'rcl_interfaces': 'rcl_interfaces',
    'rosidl_runtime_py': 'rosidl_runtime_py',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'packaging': 'python3-packaging',  # this file's version checks (pytest depends on it)
}
# Import name -> the PyPI distribution that brings it, for the imports without a rosdep key.
PIP_ONLY = {
    'mcap': 'mcap',
    'zstandard': 'mcap',  # a dependency of mcap (recording/reader.py catches its errors)
    'cyclonedds': 'cyclonedds',
    'example_robot_data': 'example-robot-data',
    'dask': 'dask[distributed]',
    'distributed': 'dask[distributed]',
    'daqp': 'daqp',
    'proxsuite': 'proxsuite',  # the tests' independent QP solver
    # The sweep's optional 'neo' peer (evaluation/neo.py, imported lazily; .venv-bench only).
    'qpsolvers': 'qpsolvers',
    'roboticstoolbox': 'roboticstoolbox-python',
    'spatialgeometry': 'spatialgeometry',
    'spatialmath': 'spatialmath-python',
}
NODES = {
    'obstacle_tracker',
    'redundancy_controller',
    'simulated_plant',
    'recorder',
    'target_sequencer',
    'collidability_system',  # the nodes composed; takes --ros-args as they do
}
ARGPARSE_SCRIPTS = {
    'replay',
    'twist_keyboard',
    'collidability_sim',
    'collidability_report',
    'collidability_sweep',
    'collidability_check',
}


# --- setup.py and the requirement files ------------------------------------------------------


def setup_keywords() -> dict:
    """The literal keyword arguments of the ``setup(...)`` call in setup.py."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    calls = [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'setup'
    ]
    assert len(calls) == 1
    keywords = {}
    for keyword in calls[0].keywords:
        try:
            keywords[keyword.arg] = ast.literal_eval(keyword.value)
        except ValueError:
            keywords[keyword.arg] = None  # computed (data_files, package name)
    return keywords


def normalized(name: str) -> str:
    """A distribution name as PEP 503 compares them."""
    return re.sub(r'[-_.]+', '-', name).lower()


def requirement_lines(path: Path) -> list[Requirement]:
    lines = (line.split('#')[0].strip() for line in path.read_text().splitlines())
    return [Requirement(line) for line in lines if line]


def pins() -> dict[str, Version]:
    pinned = {}
    for req in requirement_lines(REPO / 'constraints.txt'):
        (spec,) = req.specifier
        pinned[normalized(req.name)] = Version(spec.version)
    return pinned


def test_install_requires_are_the_runtime_requirements_with_minimums_the_pins_meet():
    install_requires = [Requirement(r) for r in setup_keywords()['install_requires']]
    runtime = requirement_lines(REPO / 'requirements.txt')
    assert sorted(normalized(r.name) for r in install_requires) == sorted(
        normalized(r.name) for r in runtime
    )
    pinned = pins()
    for req in install_requires:
        assert req.specifier, f'{req.name}: give a minimum version'
        assert req.specifier.contains(pinned[normalized(req.name)]), (req, pinned[req.name])
    numpy = next(r for r in install_requires if r.name == 'numpy')
    assert str(numpy.specifier) == '>=1.26'


def test_python_requires_and_extras():
    keywords = setup_keywords()
    assert keywords['python_requires'] == '>=3.10'
    assert 'tests_require' not in keywords
    tests = {normalized(r.name) for r in requirement_lines(REPO / 'requirements-test.txt')}
    pinned = pins()
    for extra, requirements in keywords['extras_require'].items():
        for text in requirements:
            req = Requirement(text)
            assert normalized(req.name) in tests, (extra, text)
            assert req.specifier.contains(pinned[normalized(req.name)]), (extra, text)


def test_console_scripts_are_classified_and_point_at_a_main():
    scripts = {}
    for line in setup_keywords()['entry_points']['console_scripts']:
        name, _, target = (part.strip() for part in line.partition('='))
        scripts[name] = target
    assert set(scripts) == NODES | ARGPARSE_SCRIPTS
    for target in scripts.values():
        module, _, function = target.partition(':')
        path = REPO / (module.replace('.', '/') + '.py')
        functions = {n.name for n in ast.parse(path.read_text()).body if hasattr(n, 'name')}
        assert function in functions, target


# --- package.xml -----------------------------------------------------------------------------


def third_party_imports(root: Path, helpers: bool = False) -> set[str]:
    """Top-level names imported under ``root`` that are neither stdlib nor ours.

    ``helpers``: the files under ``root`` are also importable by their own name (the tests'
    helper modules, e.g. ``node_helpers``), so those names are ours too.
    """
    local = {p.stem for p in root.rglob('*.py')} if helpers else set()
    names = set()
    for path in root.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {alias.name.split('.')[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - local - {PACKAGE, '__future__'}


def message_packages(root: Path, skip: str) -> set[str]:
    """ROS packages named in ``'pkg/msg/Type'`` literals (message classes looked up by name).

    Docstrings do not count, nor the modules under ``skip``: the standalone DDS runtime takes
    its definitions from rosbags' Jazzy store, never from an installed ROS package.
    """
    found = set()
    for path in root.rglob('*.py'):
        if path.is_relative_to(root / skip):
            continue
        tree = ast.parse(path.read_text())
        docstrings = {
            id(node.body[0].value)
            for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and node.body
            and isinstance(node.body[0], ast.Expr)
            and isinstance(node.body[0].value, ast.Constant)
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if id(node) not in docstrings:
                    found |= set(re.findall(r'\b([a-z][a-z0-9_]*)/msg/[A-Z]\w*', node.value))
    return found - {'pkg'}  # the placeholder of help texts ('name:pkg/msg/Type')


def declared(xml_text: str) -> dict[str, set[str]]:
    """``{'exec': keys, 'test': keys, 'pip': distributions}`` of a package.xml."""
    root = ET.fromstring(xml_text)

    def texts(tag: str) -> set[str]:
        return {e.text.strip() for e in root.iter(tag)}

    return {
        'exec': texts('exec_depend') | texts('depend'),
        'test': texts('test_depend') | texts('depend'),
        'pip': set(re.findall(r'pip-only:\s*(\S+)', xml_text)),
    }


def undeclared(imports: set[str], kinds: tuple[str, ...], xml_text: str) -> list[str]:
    """The imports that package.xml neither declares (as one of ``kinds``) nor lists pip-only."""
    keys = declared(xml_text)
    missing = []
    for name in sorted(imports):
        if name in ROSDEP_KEYS:
            if not any(ROSDEP_KEYS[name] in keys[kind] for kind in kinds):
                missing.append(f'{name}: <{kinds[0]}_depend>{ROSDEP_KEYS[name]}')
        elif name in PIP_ONLY:
            if PIP_ONLY[name] not in keys['pip']:
                missing.append(f'{name}: a "pip-only: {PIP_ONLY[name]}" line')
        else:
            missing.append(f'{name}: unknown here; add its rosdep key or pip-only distribution')
    return missing


def package_xml() -> str:
    return (REPO / 'package.xml').read_text()


def test_every_import_of_the_package_has_a_rosdep_key_or_a_pip_only_line():
    imports = third_party_imports(REPO / PACKAGE)
    assert {'numpy', 'pinocchio', 'coal', 'rosbags', 'PIL', 'rosidl_runtime_py'} <= imports
    assert undeclared(imports, ('exec',), package_xml()) == []


def test_every_import_of_the_tests_is_declared_for_the_tests():
    imports = third_party_imports(REPO / 'test', helpers=True)
    assert {'pytest', 'hypothesis'} <= imports
    assert undeclared(imports, ('test', 'exec'), package_xml()) == []


def test_every_message_package_named_is_an_exec_depend_and_no_key_is_stale():
    messages = message_packages(REPO / PACKAGE, skip='runtime/dds')
    assert {'sensor_msgs', 'builtin_interfaces', 'rosgraph_msgs'} <= messages
    keys = declared(package_xml())
    assert messages - keys['exec'] == set()
    used = {ROSDEP_KEYS[n] for n in third_party_imports(REPO / PACKAGE) if n in ROSDEP_KEYS}
    assert keys['exec'] - used - messages == set()


def test_the_check_reports_what_package_xml_lacks():
    xml_text = package_xml().replace('<exec_depend>coal</exec_depend>', '')
    xml_text = xml_text.replace('pip-only: mcap', 'pip: mcap')
    assert undeclared({'coal', 'mcap', 'numpy', 'leftpad'}, ('exec',), xml_text) == [
        'coal: <exec_depend>coal',
        'leftpad: unknown here; add its rosdep key or pip-only distribution',
        'mcap: a "pip-only: mcap" line',
    ]


# --- the wheel, installed ---------------------------------------------------------------------


def _venv_key() -> str:
    text = b''.join((REPO / name).read_bytes() for name in ('constraints.txt', 'setup.py'))
    return hashlib.sha256(text + sys.version.encode()).hexdigest()


def _pip(python: Path, *args: str, timeout: float = 1200.0) -> None:
    """Run this environment's pip on the environment of ``python`` (``--python``, pip >= 22.3).

    A recent pip resolves several times faster than the one a new venv bundles.
    """
    done = subprocess.run(
        [sys.executable, '-m', 'pip', '--python', str(python), '--disable-pip-version-check']
        + ['-q', *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def installed_venv(wheel: Path) -> Path:
    """A virtual environment with ``wheel`` and what pip resolves from its metadata."""
    venv = Path(os.environ.get('COLLIDABILITY_PKGTEST_VENV', REPO / '.venv-pkgtest'))
    python = venv / 'bin' / 'python'
    stamp = venv / '.collidability_pkgtest_stamp'
    key = _venv_key()
    constraints = str(REPO / 'constraints.txt')
    if not stamp.is_file() or stamp.read_text() != key:
        shutil.rmtree(venv, ignore_errors=True)
        # No pip of its own (_pip installs into it from outside): a pip user's environment
        # after the install, less pip itself.
        subprocess.run(
            [sys.executable, '-m', 'venv', '--without-pip', str(venv)], check=True, timeout=300
        )
        # --no-compile: no .pyc of the whole environment up front (Python writes those of what
        # it imports); the install is what it checks, not byte-compilation.
        _pip(python, 'install', '--no-compile', '-c', constraints, str(wheel))
        stamp.write_text(key)
    else:  # same constraints and setup.py: same dependencies; only our code changed
        _pip(python, 'install', '--force-reinstall', '--no-deps', str(wheel))
    _pip(python, 'check')
    return venv


def _clean_env(venv: Path, domain: int) -> dict[str, str]:
    """The environment of a pip user: the venv's bin on PATH, nothing of this checkout."""
    keep = {k: v for k, v in os.environ.items() if k in ('HOME', 'LANG', 'TMPDIR', 'USER')}
    return dict(
        keep,
        PATH=f'{venv / "bin"}:/usr/local/bin:/usr/bin:/bin',
        ROS_DOMAIN_ID=str(domain),
        PYTHONUNBUFFERED='1',
    )


def source_copy(target: Path) -> Path:
    """The files a clone of this tree has (tracked and new, nothing ignored), under ``target``.

    The wheel is built from such a copy: an in-tree build would also pack whatever a previous
    build left in build/ (modules since moved or deleted).
    """
    listing = subprocess.run(
        ['git', 'ls-files', '-z', '--cached', '--others', '--exclude-standard'],
        cwd=REPO,
        capture_output=True,
        check=True,
    ).stdout.decode()
    for name in filter(None, listing.split('\0')):
        if (REPO / name).is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, target / name)
    return target


@pytest.fixture(scope='module')
def pip_install(tmp_path_factory):
    dist = tmp_path_factory.mktemp('dist')
    source = source_copy(tmp_path_factory.mktemp('source'))
    build = subprocess.run(
        [sys.executable, '-m', 'pip', 'wheel', '-q', '--no-deps', '--no-build-isolation']
        + ['-w', str(dist), str(source)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    (wheel,) = dist.glob('*.whl')
    return installed_venv(wheel)


@pytest.mark.packaging
def test_the_installed_console_scripts_start(pip_install, tmp_path):
    env = _clean_env(pip_install, domain_ids.new_domain())
    for name in sorted(ARGPARSE_SCRIPTS):
        done = subprocess.run(
            [name, '--help'], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0 and done.stdout.startswith('usage: '), done.stderr
    # The nodes take --ros-args, not --help: without a parameter file they stop at once, naming
    # the first required parameter (so everything they import is installed).
    for name in sorted(NODES):
        done = subprocess.run(
            [name, '--help'], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
        )
        out = done.stdout + done.stderr
        assert done.returncode == 2 and 'invalid parameter' in out, out
        assert 'Traceback' not in out, out


@pytest.mark.packaging
def test_the_installed_share_configs_load_with_the_installed_robot_files(pip_install, tmp_path):
    """Every shipped parameter file loads from the install: its robot files resolve there.

    Running the nodes from an install is scripts/ci_colcon.sh's (the colcon install: the three
    nodes through the installed run_nodes.sh, recorded); here the wheel's share/ is checked
    without compiling the kernels a second time.
    """
    share = pip_install / 'share' / PACKAGE
    names = sorted(p.name for p in (REPO / 'config').glob('*.yaml'))
    assert names and names == sorted(p.name for p in (share / 'config').glob('*.yaml'))
    script = (
        'import sys\n'
        'import collidability_ros\n'
        'from collidability_ros.core.config.scenario import load_scenario\n'
        'for path in sys.argv[1:]:\n'
        '    scenario = load_scenario(path)\n'
        '    print(path, scenario.controller.robot.nv, collidability_ros.__file__)\n'
    )
    done = subprocess.run(
        [str(pip_install / 'bin' / 'python'), '-c', script]
        + [str(share / 'config' / name) for name in names],
        cwd=tmp_path,
        env=_clean_env(pip_install, 0),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) == len(names), done.stdout
    # The package that loaded them is the installed one, not this checkout's.
    for line in lines:
        loaded_from = Path(line.split()[-1])
        assert loaded_from.is_relative_to(pip_install), line
        assert not loaded_from.is_relative_to(REPO / PACKAGE), line


def test_the_license_file_is_the_apache_2_0_text_the_metadata_declare():
    text = (REPO / 'LICENSE').read_text()
    assert text.lstrip().startswith('Apache License') and 'Version 2.0, January 2004' in text
    assert 'END OF TERMS AND CONDITIONS' in text
    assert '<license>Apache-2.0</license>' in package_xml()
    assert "license='Apache-2.0'" in (REPO / 'setup.py').read_text()
