"""The one rule for a number written in an input file (arm file, recording, loadings).

Python's float() also reads `1_000`, Arabic-Indic or full-width digits and surrounding
whitespace, and YAML 1.1 reads `010` as 8 and `1:30` as 90: each a silent wrong answer in a
data file. A number here is a plain ASCII decimal literal (an optional sign, digits with at most
one point, an optional exponent), or inf/nan, which the callers refuse as not finite by name.
"""
from __future__ import annotations

import re

_DECIMAL = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?", re.ASCII)
_NONFINITE = re.compile(r"[-+]?(?:inf|infinity|nan)", re.ASCII | re.IGNORECASE)


def is_decimal(text: str) -> bool:
    """Whether `text` is a plain decimal literal (no underscores, no non-ASCII digits)."""
    return _DECIMAL.fullmatch(text) is not None


def parse_decimal(text: str) -> float:
    """The float of a plain decimal literal (or inf/nan); ValueError otherwise.

    A literal too large for a double gives inf, like float(): callers check finiteness."""
    if _DECIMAL.fullmatch(text) or _NONFINITE.fullmatch(text):
        return float(text)
    raise ValueError(f"not a plain decimal number: {text!r}")


def option_float(text: str) -> float:
    """argparse `type=` for a number on the command line: the same plain-decimal rule."""
    import argparse
    try:
        return parse_decimal(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a plain decimal number: {text!r}") from None


_INTEGER = re.compile(r"[-+]?[0-9]+", re.ASCII)


def option_int(text: str) -> int:
    """argparse `type=` for a whole number on the command line: ASCII digits only (int() also
    takes `1_000` and Arabic-Indic digits)."""
    import argparse
    if _INTEGER.fullmatch(text.strip()) is None:
        raise argparse.ArgumentTypeError(f"not a plain whole number: {text!r}")
    return int(text)
