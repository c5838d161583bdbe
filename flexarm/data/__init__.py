"""Reference data shipped with flexarm, so that the demo and the tests need nothing outside the
repository (copies of the shared thesis tables and of the spec's example recordings).

- thesis_tables/: J. Feng (1993), tables as clean CSV (typed from the thesis; see its README).
- spec_examples/: two recordings made by an independent simulator (spec/examples/README.md).
"""
from pathlib import Path

HERE = Path(__file__).resolve().parent
THESIS_TABLES = HERE / "thesis_tables"
SPEC_EXAMPLES = HERE / "spec_examples"


def thesis_table(name: str) -> Path:
    """Path of a thesis table by file name, e.g. 'table02_aluminum_identification.csv'."""
    p = THESIS_TABLES / name
    if not p.exists():
        raise FileNotFoundError(f"no thesis table {name!r} in {THESIS_TABLES}")
    return p
