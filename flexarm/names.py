"""Arm names (arm-file spec: [a-z0-9_-]+) and the identifiers made of them, in one place.

The name is the generated folder's and files' name (generated/<name>/<name>.h); the identifier
is what C functions, macros and CasADi's generated C are prefixed with.
"""
from __future__ import annotations

import re

NAME_RE = re.compile(r"[a-z0-9_-]+", re.ASCII)       # the spec's rule, matched in full
# Names the spec's rule allows but a generated folder cannot carry: generated/<name>/<name>.h
# found through `-I generated/<name>` would shadow the C (or POSIX) header of that name, and
# __pycache__ is Python's own folder.
RESERVED_NAMES = frozenset({
    "assert", "complex", "ctype", "errno", "fenv", "float", "inttypes", "iso646", "limits",
    "locale", "math", "setjmp", "signal", "stdalign", "stdarg", "stdatomic", "stdbit", "stdbool",
    "stdckdint", "stddef", "stdint", "stdio", "stdlib", "stdnoreturn", "string", "tgmath",
    "threads", "time", "uchar", "wchar", "wctype",
    "dirent", "dlfcn", "fcntl", "pthread", "sched", "strings", "unistd", "__pycache__",
    # the C controller's headers, compiled beside every arm's (runtime/c/, embedded/;
    # tests/test_hostile24.py keeps this list complete)
    "controller", "second_order", "arm_glue"})
# The C controller's prefix: an arm whose identifier is `fa` or starts `fa_` would define
# FA_OK, fa_fk, ... beside the controller's own FA_OK, fa_control_step, ...
CONTROLLER_PREFIX = "fa"


def reserved_identifier(name: str) -> bool:
    """Whether the arm's C identifier falls in the controller's namespace."""
    ident = identifier(name)
    return ident == CONTROLLER_PREFIX or ident.startswith(CONTROLLER_PREFIX + "_")


def identifier(name: str) -> str:
    """The C, Python and CasADi identifier of an arm name (the one mapping; names are
    [a-z0-9_-]+). Runs of '-' and '_' become one '_' and none is left at either end (CasADi
    refuses '__' and a leading '_'; C reserves them); a name not starting with a letter gets
    'arm_' before it. Two arms whose names map to one identifier cannot link into one program."""
    ident = "_".join(p for p in re.split(r"[-_]+", name) if p)
    return ident if ident[:1].isalpha() else ("arm_" + ident).rstrip("_")

# What `flexarm import-urdf` writes where URDF carries no number (EI), and every reader refuses.
FILL_IN = "FILL IN:"
