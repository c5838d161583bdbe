"""The `flexarm` command: every subcommand is registered here, in `COMMANDS`, and nowhere else.
This file routes, and turns bad input into a one-line message and exit status 2.

A subcommand is a command module (`*_cmd.py` or `command.py` beside the code that does the work)
providing `add_arguments(parser)` and `run(args) -> int`. Modules are imported only when their
subcommand runs, so `flexarm simulate` never loads the code generators.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from flexarm.errors import InputError

# name -> (module, one-line help)
COMMANDS = {
    "zconstants": ("flexarm.derive.zconstants_cmd", "Z1..Z6 and compliances of every link of an arm file"),
    "identify": ("flexarm.derive.identify_cmd", "fit Z1..Z6 by least squares from calibration loadings (thesis ch. III)"),
    "derive": ("flexarm.derive.derive_cmd", "derive kinematics and write generated/<name>/ (Python, CasADi, C)"),
    "import-urdf": ("flexarm.derive.urdf_import_cmd", "an arm file from a planar serial chain in URDF (lengths, weights; EI to fill)"),
    "simulate": ("flexarm.sim.simulate_cmd", "drive the quasi-static plant: rigid vs compensated poses"),
    "diagnose": ("flexarm.diagnose.command", "find, name and fit the physics a recording shows the model left out"),
    "prove": ("flexarm.diagnose.proofs.prove_cmd", "concealed-effect demonstration of the diagnosis"),
    "arms": ("flexarm.derive.arms_cmd", "the shipped arms, whose names stand for an arm file in every command"),
    "demo": ("flexarm.sim.demo", "the thesis reproduced: Tables X/XI, Fig. 16, the two-link experiment"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):            # argparse's own usage errors: exit 2 as well, one line
        print(f"{self.prog}: error: {message} (usage: {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = _Parser(prog="flexarm", description="Deflection compensation for flexible arms.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (_, help_) in COMMANDS.items():
        sub.add_parser(name, help=help_, add_help=False)
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if argv else 2
    name = argv[0]
    if name not in COMMANDS:
        parser.error(f"unknown command {name!r} (choose from {', '.join(COMMANDS)})")
    try:
        # inside the try: Ctrl-C while numpy, sympy or casadi load (seconds) is an interrupt too
        module = importlib.import_module(COMMANDS[name][0])
        cmd = _Parser(prog=f"flexarm {name}", description=COMMANDS[name][1])
        module.add_arguments(cmd)
        args = cmd.parse_args(argv[1:])
        return int(module.run(args) or 0)
    except InputError as exc:
        print(f"flexarm {name}: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:           # outputs are written whole or not at all (flexarm.outpaths)
        print(f"flexarm {name}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
