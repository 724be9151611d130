"""Progress bars for long operations (sweeps, refinement, simulations, HTML export): tqdm on stderr.

A bar is drawn on a terminal only, so CI logs and notebooks stay quiet unless asked: every
long operation takes ``progress`` = None (draw when stderr is a terminal), True (always) or
False (never).
"""

from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(total: int, desc: str, unit: str, progress: bool | None = None, **options) -> tqdm:
    """A tqdm bar of ``total`` ``unit``s on stderr with an ETA.

    Parameters
    ----------
    total : int
        Number of steps.
    desc, unit : str
        Label and unit shown (``"simulate"``, ``"step"``).
    progress : bool or None
        None: draw only when stderr is a terminal; True / False: always / never.
    **options
        Passed to :class:`tqdm.tqdm` (``initial``, ``leave``...).
    """
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                disable=None if progress is None else not progress, **options)
