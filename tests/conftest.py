"""The order in which `make test`'s workers take the files (pytest-xdist `--dist loadfile` hands
them out in collection order, each file whole to one worker as it becomes free).

The longest files go first, so that no worker starts a long file while the other has nothing
left: with the alphabetical order, test_wheel.py (the wheel built and installed, then a prove
run with two processes: a quarter of the suite's CPU) came last. The tests inside a file keep
their order (test_wheel's last test checks what the others left behind).
Measured CPU per file, longest first (docs/notes/2026-12-17c/issue21d.md); a file not listed
keeps its place after these.
"""
from __future__ import annotations

LONGEST_FIRST = ("test_wheel.py", "test_hostile24.py", "test_drift.py", "test_beam.py", "test_hostile.py",
                 "test_open_variables.py", "test_embedded.py", "test_prove_open.py", "test_armfile.py",
                 "test_c_bit_for_bit.py", "test_generated_c.py")


def pytest_configure(config):
    # pytest-xdist >= 3.6 reorders loadfile's files by their number of tests, largest first (its
    # --loadscope-reorder, on by default), which undoes the order below: test_wheel.py (16 tests,
    # the longest) then started 60 % into the run (docs/notes/2026-12-18/issue21f.md).
    if getattr(config.option, "loadscopereorder", None):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))      # stable: the rest keep their order
