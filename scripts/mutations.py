"""Mutation check: apply each breakage of ``scripts/mutations.toml`` to a copy, run its tests.

``python scripts/mutations.py [--list] [--check] [--keep] [--no-baseline] [NAME ...]``
(``scripts/mutations.sh`` runs it in the project's venv.) ``--check`` only tells whether each
mutation's text is found exactly once in the checkout's file, without copying or testing.

The working tree (tracked and untracked, not ignored files, with their modification times, and
the compiled kernels' caches in ``collidability_ros/core/**/__pycache__``, which stay valid for
every file a mutation leaves alone: a mutated kernel file's own kernels compile again, and the
core's loader drops the caches of those that import it) is copied once into a temporary
directory; the checkout's files are never written. First each mutation's tests run on the
unmutated copy (the baseline: it must pass, else a "killed" would mean nothing; a mutation whose
tests fail unmutated is reported as an error, not run). Then, per mutation, a fresh copy of that
base gets the breakage (an exact text, found exactly once, replaced) and its tests
run there (``PYTHONPATH`` is the copy: it wins over the editable install, checked each time).
One line per mutation: ``killed`` (its tests failed) or ``survived`` (they passed). Exit
status: 0 if every mutation was killed, 1 if one survived, 2 on an error (baseline failure, a
text not found, a copy importing the checkout's package).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time

import tomllib

__all__ = ['main']

REPO = Path(__file__).resolve().parents[1]
LIST = REPO / 'scripts' / 'mutations.toml'
CORE = Path('collidability_ros') / 'core'


class MutationError(Exception):
    """A mutation that cannot be applied (its text is not in the file exactly once)."""


def _load(path: Path) -> list[dict]:
    with path.open('rb') as f:
        mutations = tomllib.load(f)['mutation']
    for m in mutations:
        missing = {'name', 'claim', 'file', 'find', 'replace', 'tests'} - set(m)
        if missing:
            raise SystemExit(f'mutations.toml: {m.get("name", "?")} lacks {sorted(missing)}')
    return mutations


def _copy_tree(source: Path, target: Path) -> None:
    """The working tree's files (as ``git ls-files`` lists them) and the kernels' cache."""
    listed = subprocess.run(
        ['git', 'ls-files', '-z', '--cached', '--others', '--exclude-standard'],
        cwd=source,
        check=True,
        capture_output=True,
    ).stdout.split(b'\0')
    for raw in listed:
        if not raw:
            continue
        rel = Path(os.fsdecode(raw))
        if not (source / rel).is_file():  # deleted in the working tree
            continue
        (target / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source / rel, target / rel)
    for item in (source / CORE).glob('**/__pycache__/*.nb[ic]'):
        rel = item.relative_to(source)
        (target / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(item, target / rel)


def _environment(tree: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE='1')
    env.pop('NUMBA_CACHE_DIR', None)  # the copy's own in-tree cache
    return env


def _check_imports_the_copy(tree: Path, env: dict[str, str]) -> None:
    code = 'import collidability_ros, sys; print(collidability_ros.__file__)'
    out = subprocess.run(
        [sys.executable, '-c', code], cwd=tree, env=env, capture_output=True, text=True
    )
    where = Path(out.stdout.strip() or '/nowhere').resolve()
    if not where.is_relative_to(tree.resolve()):
        raise SystemExit(f'error: the copy imports {where}, not itself: {out.stderr}')


def _compile_site_packages() -> None:
    """Byte-compile the environment's packages once (the runs below write no ``.pyc``).

    The copies run with PYTHONDONTWRITEBYTECODE (a mutated file copied with its old
    modification time and size would load its stale ``.pyc``); without the environment's own
    ``.pyc`` every process of every mutation would compile numpy, numba and the rest again.
    """
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONDONTWRITEBYTECODE'}
    purelib, platlib = sysconfig.get_paths()['purelib'], sysconfig.get_paths()['platlib']
    for path in dict.fromkeys((purelib, platlib)):
        command = [sys.executable, '-m', 'compileall', '-q', '-j', '0', path]
        subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL)


def _compile_kernels(tree: Path, env: dict[str, str]) -> None:
    """Fill the copy's kernel caches once, before pytest and its node processes all compile."""
    code = 'from collidability_ros.core import _compiled; _compiled.compile_all()'
    subprocess.run([sys.executable, '-c', code], cwd=tree, env=env, check=True)


def _pytest(tree: Path, env: dict[str, str], tests: list[str], log: Path) -> tuple[int, str]:
    args = [sys.executable, '-m', 'pytest', '-q', '-x', *tests]
    with log.open('w') as out:
        code = subprocess.run(args, cwd=tree, env=env, stdout=out, stderr=subprocess.STDOUT)
    lines = [line for line in log.read_text().splitlines() if line.strip()]
    return code.returncode, lines[-1] if lines else ''


def _mutated(tree: Path, mutation: dict) -> str:
    """The text of the mutation's file in ``tree`` with its breakage applied.

    Raises:
        MutationError: no ``find`` text (or no single alternative) occurs exactly once.
    """
    path = tree / mutation['file']
    if not path.is_file():
        raise MutationError(f'no file {mutation["file"]}')
    text = path.read_text()
    finds, replaces = mutation['find'], mutation['replace']
    if isinstance(finds, str):
        finds, replaces = [finds], [replaces]
    present = [(f, r) for f, r in zip(finds, replaces, strict=True) if f in text]
    if len(present) != 1 or text.count(present[0][0]) != 1:
        counts = [text.count(f) for f in finds]
        raise MutationError(f'its text occurs {counts} times in {mutation["file"]}')
    return text.replace(*present[0])


def _apply(tree: Path, mutation: dict) -> None:
    """Replace the one ``find`` text (or the one alternative present) by its ``replace``."""
    (tree / mutation['file']).write_text(_mutated(tree, mutation))


def _check(mutations: list[dict]) -> int:
    """One line per mutation whose text is not in the checkout's file exactly once; 2 if any."""
    errors = 0
    for m in mutations:
        try:
            _mutated(REPO, m)
        except MutationError as err:
            errors += 1
            print(f'{"error":8s} {m["name"]}  ({err})', flush=True)
    print(f'{len(mutations) - errors} of {len(mutations)} mutations apply to the checkout')
    return 2 if errors else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('names', nargs='*', help='only these mutations (default: all)')
    parser.add_argument('--list', action='store_true', help='print the mutations and exit')
    parser.add_argument(
        '--check', action='store_true', help='only check that each text is found once'
    )
    parser.add_argument('--keep', action='store_true', help='keep the temporary copies')
    parser.add_argument('--no-baseline', action='store_true', help='skip the unmutated run')
    args = parser.parse_args(argv)
    mutations = _load(LIST)
    if args.names:
        unknown = set(args.names) - {m['name'] for m in mutations}
        if unknown:
            raise SystemExit(f'unknown mutations: {sorted(unknown)}')
        mutations = [m for m in mutations if m['name'] in args.names]
    if args.list:
        for m in mutations:
            print(f'{m["name"]}: {m["claim"]} [{" ".join(m["tests"])}]')
        return 0
    if args.check:
        return _check(mutations)
    work = Path(tempfile.mkdtemp(prefix='collidability-mutations-'))
    started = time.monotonic()
    try:
        base = work / 'base'
        base.mkdir()
        _copy_tree(REPO, base)
        env = _environment(base)
        _check_imports_the_copy(base, env)
        _compile_site_packages()
        _compile_kernels(base, env)
        broken: set[tuple[str, ...]] = set()
        if not args.no_baseline:
            for tests in dict.fromkeys(tuple(m['tests']) for m in mutations):
                log = work / f'baseline-{len(broken)}-{abs(hash(tests))}.log'
                code, last = _pytest(base, env, list(tests), log)
                if code != 0:
                    broken.add(tests)
                    args.keep = True
                    print(f'baseline FAILS: {" ".join(tests)} ({last}; {log})', flush=True)
            print(f'baseline: the unmutated tests ran in {time.monotonic() - started:.0f} s')
        survived = errors = 0
        for m in mutations:
            if tuple(m['tests']) in broken:
                errors += 1
                print(f'{"error":8s} {m["name"]}  (its tests fail unmutated)', flush=True)
                continue
            t0 = time.monotonic()
            tree = work / m['name']
            shutil.copytree(base, tree, symlinks=True)
            try:
                _apply(tree, m)
            except MutationError as err:
                errors += 1
                print(f'{"error":8s} {m["name"]}  ({err})', flush=True)
                shutil.rmtree(tree, ignore_errors=True)
                continue
            env = _environment(tree)
            _check_imports_the_copy(tree, env)
            if m['file'].startswith('collidability_ros/core/'):
                _compile_kernels(tree, env)
            code, last = _pytest(tree, env, m['tests'], work / f'{m["name"]}.log')
            verdict = 'killed' if code != 0 else 'survived'
            survived += code == 0
            print(f'{verdict:8s} {m["name"]}  ({time.monotonic() - t0:.0f} s; {last})', flush=True)
            if not args.keep:
                shutil.rmtree(tree, ignore_errors=True)
        killed = len(mutations) - survived - errors
        print(f'{killed} killed, {survived} survived, {errors} not run, in '
              f'{time.monotonic() - started:.0f} s')  # fmt: skip
        return 2 if errors else 1 if survived else 0
    finally:
        if args.keep:
            print(f'copies and logs kept in {work}')
        else:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
    sys.exit(main())
