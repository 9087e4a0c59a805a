"""README.md and docs/*.md: every relative link and every repository path they name exists.

- A Markdown link or image ``[text](target)`` that is not a URL must name a file or folder
  relative to the page, and a ``#fragment`` a heading of the page it points to (GitHub's
  anchors: lower case, punctuation dropped, spaces as hyphens).
- A path in inline code that starts at a top-level folder of the repository (``docs/...``,
  ``scripts/...``, ``test/...``) or of the package (``core/...``, ``nodes/...``, read under
  ``collidability_ros/``) must exist; placeholders (``<arm>``, ``*``, ``{item}``) are not
  paths and are skipped.
Code blocks are skipped: they hold commands and output, not links.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = sorted([REPO / 'README.md', *(REPO / 'docs').glob('*.md')])

_FENCE = re.compile(r'^\s*(```|~~~).*?^\s*\1', re.S | re.M)
_CODE = re.compile(r'(`+)(.+?)\1', re.S)
_LINK = re.compile(r'!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
_REPO_DIRS = ('docs', 'scripts', 'test', 'bench', 'config', 'collidability_ros', 'results')
_PACKAGE_DIRS = ('core', 'nodes', 'runtime', 'messages', 'recording', 'plots', 'cli')
_PLACEHOLDER = re.compile(r'[<>*{}$?\[\]|]|\.\.\.')


def _prose(text: str) -> str:
    """The text without fenced code blocks (their lines kept as blanks)."""
    return _FENCE.sub(lambda m: '\n' * m.group(0).count('\n'), text)


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading's text."""
    text = _CODE.sub(lambda m: m.group(2), heading.strip().lower())
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', text)  # a link's text
    text = re.sub(r'[^\w\- ]', '', text)
    return text.replace(' ', '-')


def anchors(page: Path) -> set[str]:
    """Every heading anchor of ``page`` (repeated headings get ``-1``, ``-2``, ...)."""
    seen: dict[str, int] = {}
    out = set()
    for line in _prose(page.read_text(encoding='utf-8')).splitlines():
        match = re.match(r'^#{1,6}\s+(.*?)\s*#*\s*$', line)
        if not match:
            continue
        base = slug(match.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f'{base}-{n}')
    return out


def broken_links(page: Path) -> list[str]:
    """``target: why`` for each relative link of ``page`` that does not resolve."""
    text = _CODE.sub('', _prose(page.read_text(encoding='utf-8')))
    problems = []
    for target in _LINK.findall(text):
        if re.match(r'^[a-z][a-z0-9+.-]*:', target):  # http:, https:, mailto:
            continue
        path, _, fragment = target.partition('#')
        resolved = (page.parent / path).resolve() if path else page
        if not resolved.exists():
            problems.append(f'{target}: no {Path(os.path.relpath(resolved, REPO)).as_posix()}')
        elif fragment and resolved.suffix == '.md' and fragment not in anchors(resolved):
            problems.append(f'{target}: no heading #{fragment} in {resolved.name}')
    return problems


def missing_paths(page: Path) -> list[str]:
    """Repository paths named in inline code on ``page`` that do not exist."""
    problems = []
    for _, code in _CODE.findall(_prose(page.read_text(encoding='utf-8'))):
        for word in code.split():
            word = word.rstrip('.,;:)').split(':')[0]
            head = word.split('/')[0]
            if '/' not in word or _PLACEHOLDER.search(word):
                continue
            if head in _REPO_DIRS:
                path = REPO / word
            elif head in _PACKAGE_DIRS:
                path = REPO / 'collidability_ros' / word
            else:
                continue
            if not path.exists():
                problems.append(word)
    return problems


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_resolves(page):
    assert broken_links(page) == []


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_repository_path_in_code_exists(page):
    assert missing_paths(page) == []


def test_the_checks_find_what_is_broken(tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], 'REPO', tmp_path)
    (tmp_path / 'docs').mkdir()
    (tmp_path / 'scripts').mkdir()
    (tmp_path / 'scripts' / 'demo.sh').write_text('')
    (tmp_path / 'docs' / 'a.md').write_text('# A page\n\n## The `b` part, too\n')
    page = tmp_path / 'README.md'
    page.write_text(
        '# Top\n[ok](docs/a.md) [ok](docs/a.md#the-b-part-too) [ok](#top) '
        '[gone](docs/gone.md) [bad anchor](docs/a.md#nope) ![img](docs/x.png) '
        '[web](https://example.org/x.md) `[not a link](docs/none.md)`\n'
        '```\n[in a block](docs/none.md) `scripts/none.sh`\n```\n'
        '`scripts/demo.sh` `scripts/gone.sh` `config/<arm>.yaml` `results/sweeps/*/`\n'
    )
    assert broken_links(page) == [
        'docs/gone.md: no docs/gone.md',
        'docs/a.md#nope: no heading #nope in a.md',
        'docs/x.png: no docs/x.png',
    ]
    assert missing_paths(page) == ['scripts/gone.sh']
