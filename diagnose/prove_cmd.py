"""`flexarm prove`: run the concealed-effect demonstration (flexarm.diagnose.prove) and print its table."""
from __future__ import annotations

import json
import os
import time

from flexarm.diagnose.prove import _jsonable, _run_all, plan, summarise, table
from flexarm.errors import InputError


def add_arguments(p):
    p.add_argument("--cases", type=int, default=216, help="recordings with one effect concealed (default 216)")
    p.add_argument("--nulls", type=int, default=60, help="recordings with nothing concealed (default 60)")
    p.add_argument("--corrupted", type=int, default=20, help="recordings with 3 corrupted rows (default 20)")
    p.add_argument("--pairs", type=int, default=16, help="recordings with two effects concealed (default 16)")
    p.add_argument("--aliased", type=int, default=8, help="backlash recordings whose torque keeps one sign (default 8)")
    p.add_argument("--seed", type=int, default=1993, help="seed of the whole run (default 1993)")
    p.add_argument("--scale", type=float, default=1.0,
                   help="multiply every concealed effect's size range (below 1: towards the detection limit)")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    p.add_argument("--json", metavar="FILE", help="also write every case and the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    for name in ("cases", "nulls", "corrupted", "pairs", "aliased"):
        if getattr(args, name) < 0:
            raise InputError(f"--{name}: must not be negative")
    if args.jobs < 1:
        raise InputError("--jobs: must be at least 1")
    out = None
    if args.json:
        try:
            out = open(args.json, "w")     # before the run: a bad path should not cost minutes
        except OSError as exc:
            raise InputError(f"{args.json}: cannot write: {exc.strerror}") from None
    cases = plan(args.cases, args.nulls, args.corrupted, args.pairs, args.aliased)
    t0 = time.perf_counter()
    if not args.scale > 0:
        raise InputError("--scale: must be positive")
    results = _run_all(args.seed, cases, args.jobs, not args.quiet, args.scale)
    summary = summarise(results)
    print(table(summary))
    print(f"wall time {time.perf_counter() - t0:.0f} s, seed {args.seed}, {args.jobs} job(s)"
          + (f", effect sizes x {args.scale:g}" if args.scale != 1.0 else ""))
    if out is not None:
        with out:
            json.dump({"summary": summary, "cases": results}, out, indent=1, default=_jsonable)
    return 0 if summary["total"]["accepted"] else 1
