"""`flexarm prove`: run the concealed-effect demonstration (flexarm.diagnose.proofs.prove) and print its table;
with `--open-world`, the demonstration on physics outside the vocabulary (flexarm.diagnose.proofs.prove_open);
with `--closed-loop`, what the diagnosis' improved arm file does to the compensated pose
(flexarm.diagnose.proofs.prove_closed)."""
from __future__ import annotations

import functools
import json
import os
import time
from pathlib import Path

from flexarm import outpaths
from flexarm.numbers import option_int
from flexarm.errors import InputError


def add_arguments(p):
    p.add_argument("--cases", type=option_int, default=216, help="recordings with one effect concealed (default 216)")
    p.add_argument("--nulls", type=option_int, default=None,
                   help="recordings with nothing concealed (default 60; with --open-world 40, half with a noise "
                        "line; with --closed-loop 8, half of each generator)")
    p.add_argument("--corrupted", type=option_int, default=20, help="recordings with 3 corrupted rows (default 20)")
    p.add_argument("--pairs", type=option_int, default=None,
                   help="recordings with two effects concealed (default 16; with --closed-loop 6)")
    p.add_argument("--aliased", type=option_int, default=8, help="backlash recordings whose torque keeps one sign (default 8)")
    p.add_argument("--sparse", type=option_int, default=24,
                   help="recordings with one effect in 20-35 poses at twice the noise (default 24)")
    p.add_argument("--seed", type=option_int, default=1993, help="seed of the whole run (default 1993)")
    p.add_argument("--scale", type=float, default=1.0,
                   help="multiply every concealed effect's size range (below 1: towards the detection limit)")
    p.add_argument("--jobs", type=option_int, default=min(2, os.cpu_count() or 1), help="worker processes")
    p.add_argument("--json", metavar="FILE", help="also write every case and the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true",
                   help="list every recording with a finding beyond the concealed effects")
    p.add_argument("--open-world", action="store_true",
                   help="physics outside the vocabulary instead (flexarm.diagnose.proofs.generate_open), each case "
                        "with a held-out second recording, and the PySINDy and Operon anchors")
    p.add_argument("--per-family", type=option_int, default=None,
                   help="with --open-world: cases per family of physics (default 15); with --closed-loop: "
                        "per named effect and per open-world family (default 2)")
    p.add_argument("--families", metavar="NAMES",
                   help="with --open-world: only these families (comma-separated) and the nulls, the "
                        "same cases as in the whole run")
    p.add_argument("--poses-scale", type=option_int, default=None, metavar="K",
                   help="with --closed-loop: recordings K times as long as the other proofs' draw (default 4, "
                        "calibration recordings; 1: the other proofs' recording lengths)")
    p.add_argument("--closed-loop", action="store_true",
                   help="each case through diagnose, --improved, derive and the compensation loop on the true "
                        "plant: the pose error of the nominal, improved and true controllers "
                        "(flexarm.diagnose.proofs.prove_closed)")


def run(args) -> int:
    if args.open_world and args.closed_loop:
        raise InputError("--closed-loop: runs the open-world families itself; give --open-world or --closed-loop")
    defaults = {"nulls": (40, 8, 60), "pairs": (16, 6, 16), "per_family": (15, 2, 15)}
    for name, (ow, cl, named) in defaults.items():
        if getattr(args, name) is None:
            setattr(args, name, ow if args.open_world else cl if args.closed_loop else named)
    for name in ("cases", "nulls", "corrupted", "pairs", "aliased", "sparse", "per_family"):
        if getattr(args, name) < 0:
            raise InputError(f"--{name.replace('_', '-')}: must not be negative")
    if args.jobs < 1:
        raise InputError("--jobs: must be at least 1")
    if args.json:           # before the run: a bad path should not cost minutes
        outpaths.check_file("--json", args.json)
    if not args.scale > 0:
        raise InputError("--scale: must be positive")
    families = [f.strip() for f in args.families.split(",") if f.strip()] if args.families else None
    if families is not None and not args.open_world:
        raise InputError("--families: only with --open-world")
    if args.poses_scale is not None and not args.closed_loop:
        raise InputError("--poses-scale: only with --closed-loop")
    if args.poses_scale is not None and args.poses_scale < 1:
        raise InputError("--poses-scale: must be at least 1")
    t0 = time.perf_counter()
    from flexarm.diagnose.proofs.prove import jsonable, listing, plan, run_all, summarise, table
    if args.closed_loop:
        from flexarm.diagnose.proofs import prove_closed as O
        cases = O.plan(args.per_family, args.pairs, args.nulls)
        results = run_all(args.seed, cases, args.jobs, not args.quiet, args.scale,
                          functools.partial(O.run_case, poses_scale=args.poses_scale))   # None: the default
        summary = O.summarise(results)
        print(O.table(summary))
        if args.verbose:
            print(O.listing(results))
    elif args.open_world:
        from flexarm.diagnose.proofs import prove_open as O
        try:
            cases = O.plan(args.per_family, args.nulls, families)
        except ValueError as exc:
            raise InputError(f"--families: {exc}") from None
        results = run_all(args.seed, cases, args.jobs, not args.quiet, args.scale, O.run_case)
        summary = O.summarise(results)
        print(O.table(summary))
        if args.verbose:
            print(O.listing(results))
    else:
        cases = plan(args.cases, args.nulls, args.corrupted, args.pairs, args.aliased, args.sparse)
        results = run_all(args.seed, cases, args.jobs, not args.quiet, args.scale)
        summary = summarise(results)
        print(table(summary))
        if args.verbose:
            print(listing(results))
    print(f"wall time {time.perf_counter() - t0:.0f} s, seed {args.seed}, {args.jobs} job(s)"
          + (f", effect sizes x {args.scale:g}" if args.scale != 1.0 else ""))
    if args.json:           # written whole at the end (flexarm.outpaths): an old FILE stays until then
        text = json.dumps({"summary": summary, "cases": results}, indent=1, default=jsonable)
        outpaths.write_file("--json", args.json, lambda p: Path(p).write_text(text))
    return 0 if summary["total"]["accepted"] else 1
