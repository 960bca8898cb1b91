"""The controllers of Sec. VII, one module per law: PD+ (23) (:mod:`.pd_plus`), P-satI-D (24)
(:mod:`.p_sati_d`), q-space PD+ (25) (:mod:`.pd_plus_q`) and open loop (:mod:`.open_loop`), plus what they
share (:mod:`.shared`: the registry, input limits, the scheduling helper).

Importing this package imports every shipped law, which registers it; :func:`controllers` is the table.
A new law is a module that registers its builder (and its settings parser) with :func:`register_controller`
(listed below if it ships with collocate) and a ``conf/controller/<name>.yaml``.
"""

from __future__ import annotations

from collocate.control.laws import open_loop, p_sati_d, pd_plus, pd_plus_q  # noqa: F401  (registration)
from collocate.control.laws.open_loop import OpenLoop, OpenLoopSettings
from collocate.control.laws.p_sati_d import ANTI_WINDUP, PSatID, PSatIDSettings
from collocate.control.laws.pd_plus import PDPlus
from collocate.control.laws.pd_plus_q import PDPlusQ, PDPlusQSettings
from collocate.control.laws.shared import (InputLimits, Law, LimitSettings, controllers, input_limits, physical_bounds,
                                           register_controller)

__all__ = ["ANTI_WINDUP", "InputLimits", "Law", "LimitSettings", "OpenLoop", "OpenLoopSettings", "PDPlus", "PDPlusQ",
           "PDPlusQSettings", "PSatID", "PSatIDSettings", "controllers", "input_limits", "physical_bounds",
           "register_controller"]
