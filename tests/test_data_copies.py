"""flexarm/data holds copies of the shared thesis tables and spec examples (so the demo and the
tests run from a clone alone). Where the shared originals sit beside the clone, the copies must
be byte-identical to them."""
import pathlib

import pytest

from flexarm.data import SPEC_EXAMPLES, THESIS_TABLES

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared"
SPEC_PAGES = pathlib.Path(__file__).resolve().parents[1] / "spec"
PAIRS = [(SHARED / "thesis" / "tables", THESIS_TABLES), (SHARED / "spec" / "examples", SPEC_EXAMPLES),
         (SHARED / "spec", SPEC_PAGES)]


@pytest.mark.parametrize("original,copy", PAIRS, ids=["thesis_tables", "spec_examples", "spec_pages"])
def test_copies_equal_the_shared_originals(original, copy):
    if not original.is_dir():
        pytest.skip(f"{original} is not beside this clone")
    names = sorted(p.name for p in original.iterdir() if p.is_file())
    assert names == sorted(p.name for p in copy.iterdir() if p.is_file() and p.name != "__init__.py")
    for n in names:
        assert (original / n).read_bytes() == (copy / n).read_bytes(), n
