"""Progress of long work (prove, quadrature fallbacks): a tqdm bar on stderr when it is a
terminal, nothing when it is piped or redirected (tqdm's `disable=None`), and nothing either
for work done within PROGRESS_DELAY_S, so quick runs print what they always printed."""
from __future__ import annotations

import sys

from tqdm import tqdm

from flexarm import tolerances as tol


def bar(total: float, desc: str, unit: str = "step", quiet: bool = False, **kw) -> tqdm:
    """A bar to update() and close() (or use as a context manager); a no-op one when quiet."""
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False,
                disable=True if quiet else None, delay=tol.PROGRESS_DELAY_S, dynamic_ncols=True, **kw)
