"""What the simulator watches at every accepted step: the model's validity and its domain.

A run whose configuration leaves where the model holds is stopped there, with a status that is not
``"success"`` and a message naming the time and the coordinate (the partial trajectory is kept):

* ``"invalid"``: ``System.valid_state(q)`` is false (e.g. a soft rod whose axial stretch reaches zero);
* ``"left_domain"``: q_j left ``System.domain[j]`` on a system whose domain is where the model holds
  (``System.watch_domain``; a pendulum declared on θ ∈ [−1.5, 1.5] that spins over is no longer that model).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from collocate.core.system import System

Array = np.ndarray

#: Relative slack (of the domain's width) before a coordinate counts as outside: the solver's own tolerance.
DOMAIN_SLACK: float = 1e-9


@dataclass(frozen=True)
class StateWatch:
    """The checks of one run (see the module docstring).

    Attributes
    ----------
    coordinates : tuple of str
        Names of q's components (for the messages).
    domain : (n, 2) array or None
        Watched box of q; None: not watched.
    valid : callable q -> bool, or None
        ``System.valid_state``.
    """

    coordinates: tuple[str, ...]
    domain: Array | None
    valid: Callable[[Array], bool] | None

    @classmethod
    def of(cls, system: System) -> StateWatch:
        """The watch of ``system``: its ``valid_state``, and its ``domain`` when ``watch_domain``."""
        box = np.asarray(system.domain, dtype=float) if system.watch_domain else None
        return cls(tuple(system.coordinates), box, system.valid_state)

    def violation(self, q: Array) -> tuple[str, str] | None:
        """(status, reason) when q is outside the model's validity or its domain, else None."""
        if self.valid is not None and not bool(self.valid(q)):
            return "invalid", "state outside the model's validity"
        if self.domain is None:
            return None
        lo, hi = self.domain[:, 0], self.domain[:, 1]
        slack = DOMAIN_SLACK * (hi - lo)
        out = np.nonzero((q < lo - slack) | (q > hi + slack))[0]
        if out.size == 0:
            return None
        j = int(out[0])
        return "left_domain", (f"{self.coordinates[j]} = {q[j]:.6g} left the model's domain "
                               f"[{lo[j]:.6g}, {hi[j]:.6g}]")


__all__ = ["DOMAIN_SLACK", "StateWatch"]
