"""The documentation's references resolve: relative links and their anchors, and the tests
it cites (README.md, docs/*.md, bench/README.md).

A renamed test or heading leaves a page pointing at nothing, which no other test sees
(docs/interop.md cited ``test_one_sawtooth_yo_equals_the_graph_bit_for_bit`` long after its
rename). File checks only: no ROS, no imports of the packages.
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md')), ROOT / 'bench' / 'README.md']
FENCE = re.compile(r'^```.*?^```', re.M | re.S)
LINK = re.compile(r'\]\(([^)\s]+)\)')
CITED_TEST = re.compile(r'\b(tests/[\w/]+\.py)::(test_\w+)')


def anchors(page: Path) -> set:
    """GitHub's anchors of a page's headings: lower case, punctuation but ``-`` and ``_``
    dropped, spaces to ``-``, a repeated heading numbered ``-1``, ``-2``, ..."""
    seen, out = {}, set()
    for line in FENCE.sub('', page.read_text(encoding='utf-8')).splitlines():
        heading = re.match(r'#+\s+(.*)', line)
        if heading:
            slug = re.sub(r'[^\w\- ]', '', heading.group(1).strip().lower()).replace(' ', '-')
            n = seen.get(slug)
            seen[slug] = 0 if n is None else n + 1
            out.add(slug if n is None else f'{slug}-{n + 1}')
    return out


def test_the_anchor_rule_is_githubs():
    page = ROOT / 'docs' / 'launcher.md'
    assert 'the-demo-scriptsdemosh-demo' in anchors(page)        # "The demo: `./scripts/..."
    assert 'composition-compose' in anchors(page)


def test_relative_links_and_their_anchors_resolve():
    broken = []
    for page in PAGES:
        name = page.relative_to(ROOT)
        for link in LINK.findall(FENCE.sub('', page.read_text(encoding='utf-8'))):
            if re.match(r'[a-z]+:', link):
                continue
            path, _, anchor = link.partition('#')
            target = (page.parent / path).resolve() if path else page
            if not target.exists():
                broken.append(f'{name}: {link}: no such file')
            elif anchor and target.suffix == '.md' and anchor not in anchors(target):
                broken.append(f'{name}: {link}: no heading #{anchor} in '
                              f'{target.relative_to(ROOT)}')
    assert not broken, broken


def test_the_tests_the_pages_cite_exist():
    missing = []
    for page in PAGES:
        for path, name in CITED_TEST.findall(page.read_text(encoding='utf-8')):
            source = ROOT / path
            where = f'{page.relative_to(ROOT)}: {path}'
            if not source.exists():
                missing.append(f'{where}: no such file')
            elif not re.search(rf'^def {name}\(', source.read_text(encoding='utf-8'), re.M):
                missing.append(f'{where}::{name}: no such test')
    assert not missing, missing
