"""Progress bars of the long stages (gains, simulate, plot): one helper, so every bar follows the same rule.

A bar is drawn only on a terminal (tqdm's ``disable=None``) and never when the command line asks for none:
``COLLOCATE_PROGRESS=0``, which the CLI sets in multirun jobs (bars of parallel jobs would interleave) and
the tests set everywhere. The stages read that switch (:func:`progress_option`) and pass it down explicitly.
"""

from __future__ import annotations

import os
from typing import Any

PROGRESS_ENV = "COLLOCATE_PROGRESS"  # "0": no progress bar (set by the CLI under multirun)


def progress_option() -> bool | None:
    """False when ``COLLOCATE_PROGRESS=0``, else None (a bar only on a terminal)."""
    return False if os.environ.get(PROGRESS_ENV) == "0" else None


def progress_bar(progress: bool | None, total: float, desc: str, unit: str = "it", bar_format: str | None = None) -> Any:
    """A tqdm bar (``progress``: None = only on a terminal, False = never, True = always).

    tqdm is imported here, not at module level: most commands draw no bar and need not load it.
    """
    from tqdm.auto import tqdm

    disable = None if progress is None else not progress
    return tqdm(total=total, desc=desc, unit=unit, disable=disable, bar_format=bar_format, leave=False)
