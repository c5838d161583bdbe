"""The one emitter of `--json` output: strict JSON (RFC 8259), or a refusal.

json.dumps writes NaN and Infinity by default, which no strict JSON parser reads. A result that
holds a non-finite number is refused with the place of the first such value, before anything is
printed: a command's stdout is either one whole JSON document or empty.
"""
from __future__ import annotations

import json
import math
import sys

from flexarm.errors import InputError


def _first_nonfinite(obj, where="$"):
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (where, obj)
    if isinstance(obj, dict):
        items = ((f"{where}.{k}", v) for k, v in obj.items())
    elif isinstance(obj, (list, tuple)):
        items = ((f"{where}[{i}]", v) for i, v in enumerate(obj))
    else:
        return None
    for w, v in items:
        hit = _first_nonfinite(v, w)
        if hit:
            return hit
    return None


def check_finite(obj, what: str) -> None:
    """InputError naming `what` (the input it came from) and the place of the first non-finite
    number in `obj`: only input out of range produces one, and it is refused, not printed."""
    hit = _first_nonfinite(obj)
    if hit:
        raise InputError(f"{what}: the result is not finite ({hit[0]} = {hit[1]}): the input is "
                         "beyond double precision or the model's range; nothing printed")


def dumps(obj, what: str, indent=2) -> str:
    """Strict JSON text of `obj` (check_finite first)."""
    check_finite(obj, what)
    return json.dumps(obj, indent=indent, allow_nan=False)


def emit(obj, what: str, stream=None, indent=2) -> None:
    """Print `obj` as one strict JSON document and a newline."""
    (stream or sys.stdout).write(dumps(obj, what, indent) + "\n")
