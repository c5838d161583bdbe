"""The decision records: one number each, and every one in the README's list of them."""
import collections
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
ADRS = sorted((ROOT / "docs" / "adr").glob("[0-9][0-9][0-9][0-9]-*.md"))


def test_adr_numbers_are_unique():
    count = collections.Counter(p.name[:4] for p in ADRS)
    assert not [n for n, k in count.items() if k > 1], f"ADR numbers used twice: {count}"


def test_readme_lists_every_adr():
    row = next(line for line in (ROOT / "README.md").read_text().splitlines() if line.startswith("| `docs/adr/`"))
    listed = set(re.findall(r"\b(\d{4}) ", row))
    missing = [p.name for p in ADRS if p.name[:4] not in listed]
    assert not missing, f"README's docs/adr row does not list {missing}"
