"""`flexarm diagnose ARM.yaml RECORDING.csv [--json] [--plot FILE.png] [--improved FILE.yaml] [--statics ...]`"""
from __future__ import annotations

import sys

from flexarm import arms as shipped
from flexarm import jsonout, outpaths
from flexarm.conventions import PLANT_STATICS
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


def _readable(path):
    """As flexarm.diagnose.recording.load_recording says it (RecordingError's form), at once."""
    from flexarm.errors import located
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise InputError(located(path, None, None, f"cannot read: {exc.strerror}")) from None


def run(args) -> int:
    if args.improved_tentative and not args.improved:
        raise InputError("--improved-tentative: needs --improved FILE.yaml")
    inputs = (args.arm, args.recording)
    if args.improved:       # checked before the search: a bad path must not cost a diagnosis
        outpaths.check_file("--improved", args.improved, inputs=inputs)
    if args.plot:
        outpaths.check_file("--plot", args.plot, suffixes=outpaths.PLOT_SUFFIXES, inputs=inputs)
    shipped.read(args.arm)               # missing files are said before the model is imported
    _readable(args.recording)
    from flexarm.derive.armfile import load_arm
    from flexarm.diagnose.diagnosis import diagnose
    from flexarm.diagnose.improved import write_improved
    from flexarm.diagnose.plot import plot
    from flexarm.diagnose.recording import load_recording
    from flexarm.diagnose.report import report_text
    arm = load_arm(args.arm).with_statics(args.statics)
    rec = load_recording(args.recording, arm)
    res = diagnose(arm, rec)
    report = res.as_json()
    jsonout.check_finite(report, args.recording)
    # written under a temporary name and renamed (flexarm.outpaths): never half a file
    if args.improved:
        outpaths.write_file("--improved", args.improved,
                            lambda p: write_improved(arm, res, p, tentative=args.improved_tentative))
    if args.plot:
        outpaths.write_file("--plot", args.plot, lambda p: plot(res, p))
    if args.json:
        jsonout.emit(report, args.recording)
    else:
        sys.stdout.write(report_text(res))
        if args.improved:
            skipped = [f for f in res.findings if f.tentative] if not args.improved_tentative else []
            sys.stdout.write(f"improved model written to {args.improved}"
                             + (f" without the {len(skipped)} tentative finding(s) (--improved-tentative writes them)"
                                if skipped else "") + "\n")
        elif res.findings:
            sys.stdout.write("(--improved FILE.yaml writes the arm file with these effects, for simulate and diagnose)\n")
    return 0
