"""No committed file names the checkout's own absolute location.

Results record the commit and repository-relative paths instead.
"""

from pathlib import Path
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[1]


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(
            ['git', 'ls-files', '-z'], cwd=REPO, capture_output=True, check=True, text=True
        ).stdout
    except (OSError, subprocess.CalledProcessError) as err:
        pytest.skip(f'not a git checkout ({err})')
    return [REPO / name for name in out.split('\0') if name]


def test_no_tracked_file_contains_the_checkouts_absolute_path():
    files = _tracked()
    assert len(files) > 100  # the listing itself worked
    root = str(REPO)
    offending = []
    for path in files:
        try:
            text = path.read_text(encoding='utf-8')
        except (UnicodeDecodeError, FileNotFoundError):
            continue  # binary (figures) or deleted in the work tree
        if root in text:
            offending.append(str(path.relative_to(REPO)))
    assert offending == []
