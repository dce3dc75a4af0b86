"""
Every "DESIGN n" citation names a section of docs/design.md.

The citations in the code, the tests, the config and the README; docs/design.md is the
project's own design document.
"""
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]
NUMBER = r'\d+(?:\.\d+)?'
# "DESIGN 4", "DESIGN 2.3", lists "DESIGN 6, 8.3, 8.4" and ranges "DESIGN 3-6".
CITATION = re.compile(rf'DESIGN[ ]+({NUMBER}(?:(?:, ?|-){NUMBER})*)')
HEADING = re.compile(r'^#{2,3} (\d+(?:\.\d+)?)\.? ', re.M)


def _sections():
    return set(HEADING.findall((ROOT / 'docs' / 'design.md').read_text(encoding='utf-8')))


def _citing_files():
    for pattern in ('wmr_sim/**/*.py', 'wmr_adp_control/**/*.py', 'test/**/*.py',
                    'config/**/*.yaml', 'launch/*.py', 'README.md'):
        yield from sorted(ROOT.glob(pattern))


def test_the_design_document_has_the_numbered_sections():
    sections = _sections()
    for n in range(1, 13):
        assert str(n) in sections, n
    assert {'2.3', '4.2', '5.3', '5.4', '8.3', '8.4'} <= sections


def test_every_citation_names_a_section():
    sections = _sections()
    cited = {}
    for path in _citing_files():
        for m in CITATION.finditer(path.read_text(encoding='utf-8')):
            for n in re.split(r', ?|-', m.group(1)):
                cited.setdefault(n, []).append(path.relative_to(ROOT).as_posix())
    assert len(cited) >= 10, cited          # the code does cite it
    missing = {n: files for n, files in cited.items() if n not in sections}
    assert missing == {}
