"""Exceptions of the command line that need hydra (kept out of ``main`` so ``systems``/``inspect`` start fast)."""

from __future__ import annotations

from hydra.errors import CompactHydraException


class SweepJobFailed(CompactHydraException):
    """Raised by a failed multirun job after it printed its one-line error.

    hydra runs every job of the sweep, then re-raises the first failure; a ``CompactHydraException`` is
    printed as its message alone (no traceback) and the sweep exits non-zero.
    """

    def __init__(self, code: int) -> None:
        super().__init__(f"error: a sweep job failed (exit {code}); its error is printed above")
        self.code = code

    def __reduce__(self) -> tuple[type[SweepJobFailed], tuple[int]]:
        # joblib and submitit send a job's exception back to the sweep by pickling it
        return (SweepJobFailed, (self.code,))
