"""`flexarm diagnose ARM.yaml RECORDING.csv [--json] [--plot FILE.png] [--improved FILE.yaml] [--statics ...]`"""
from __future__ import annotations

import json
import sys

from flexarm.conventions import PLANT_STATICS
from flexarm.derive.armfile import load_arm
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.improved import write_improved
from flexarm.diagnose.plot import plot
from flexarm.diagnose.recording import load_recording
from flexarm.diagnose.report import report_text
from flexarm.errors import InputError


def add_arguments(p):
    p.add_argument("arm", help="arm file (YAML), or a shipped arm's name (flexarm arms)")
    p.add_argument("recording", help="recording (CSV)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--plot", metavar="FILE.png", help="draw residuals before and after against the explaining variable")
    p.add_argument("--improved", metavar="FILE.yaml",
                   help="write the arm file with the fitted effects (the confident ones)")
    p.add_argument("--improved-tentative", action="store_true",
                   help="with --improved: also write the tentative findings (evidence below strong)")
    p.add_argument("--statics", choices=PLANT_STATICS, default=None,
                   help="the model's statics (default: the arm file's, else linear)")


def run(args) -> int:
    if args.improved_tentative and not args.improved:
        raise InputError("--improved-tentative: needs --improved FILE.yaml")
    arm = load_arm(args.arm).with_statics(args.statics)
    rec = load_recording(args.recording, arm)
    res = diagnose(arm, rec)
    if args.improved:
        try:
            write_improved(arm, res, args.improved, tentative=args.improved_tentative)
        except OSError as exc:
            raise InputError(f"{args.improved}: cannot write: {exc.strerror}") from None
    if args.plot:
        try:
            plot(res, args.plot)
        except OSError as exc:
            raise InputError(f"{args.plot}: cannot write: {exc.strerror}") from None
    if args.json:
        sys.stdout.write(json.dumps(res.as_json(), indent=2) + "\n")
    else:
        sys.stdout.write(report_text(res))
        if args.improved:
            skipped = [f for f in res.findings if f["tentative"]] if not args.improved_tentative else []
            sys.stdout.write(f"improved model written to {args.improved}"
                             + (f" without the {len(skipped)} tentative finding(s) (--improved-tentative writes them)"
                                if skipped else "") + "\n")
        elif res.findings:
            sys.stdout.write("(--improved FILE.yaml writes the arm file with these effects, for simulate and diagnose)\n")
    return 0
