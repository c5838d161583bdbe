"""`flexarm derive ARM.yaml [--check] [--out DIR]`: derive the kinematics and write generated/<name>/."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from flexarm import arms as shipped


def add_arguments(ap: argparse.ArgumentParser):
    ap.add_argument("arm", help="arm file, e.g. my_arm.yaml, or a shipped arm's name (flexarm arms)")
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 if the committed files differ from a fresh derivation")
    ap.add_argument("--out", default=None,
                    help="root of the generated folders (default: ./generated, or the clone's generated/ inside the clone)")


def run(args) -> int:
    shipped.read(args.arm)                 # a missing file is said before SymPy is imported
    # cse rebuilds the same subexpressions over and over, and SymPy's default cache (1000
    # entries) has evicted them by then: with 100000, chain4_effects derives in 14.7 s instead
    # of 16.3 s, the same bytes (2026-12-24). SymPy reads it when imported: a command line.
    os.environ.setdefault("SYMPY_CACHE_SIZE", "100000")
    from flexarm.derive.codegen import derive, drift, stale_reasons, write
    out_dir, files = derive(args.arm, None if args.out is None else Path(args.out), writing=not args.check)
    shown = _shown(out_dir)
    if args.check:
        problems = drift(out_dir, files)
        if problems:
            print(f"flexarm derive --check: {shown} is out of date "
                  f"(run `flexarm derive {args.arm}`):", file=sys.stderr)
            for p in problems + [f"why: {r}" for r in stale_reasons(out_dir, files)]:
                print(f"  {p}", file=sys.stderr)
            return 1
        print(f"{shown}: up to date", file=sys.stderr)
        return 0
    write(out_dir, files)
    print(f"{shown}: {len(files)} files written to {out_dir.resolve()}", file=sys.stderr)
    print(f"  from Python: flexarm.runtime.kinematics.load({shown!r}), "
          f"flexarm.runtime.controller.Controller.from_generated({shown!r})", file=sys.stderr)
    _hint_package_list(out_dir)
    return 0


def _hint_package_list(out_dir: Path):
    """Inside the clone only: a new folder of the committed generated/ is a package the wheel
    carries only if pyproject.toml lists it (tests/test_layout.py). Loading it needs no listing."""
    from flexarm.derive.codegen import GENERATED, REPO
    pyproject = REPO / "pyproject.toml"
    if out_dir.parent.resolve() != GENERATED.resolve() or not pyproject.exists():
        return
    package = f"flexarm.generated.{out_dir.name}"
    if f'"{package}"' not in pyproject.read_text():
        print(f"note: add \"{package}\" to [tool.setuptools] packages in pyproject.toml",
              file=sys.stderr)


def _shown(p: Path) -> str:
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(p)
