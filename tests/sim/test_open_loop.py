"""The open-loop front end needs no targets: it integrates the same closed-loop right-hand side with the same
driver as the simulator, so a constant input gives the trajectory of the registered ``open_loop`` law."""

from __future__ import annotations

import numpy as np
import pytest

from collocate.core.settings import ConfigError
from collocate.sim.open_loop import integrate
from collocate.sim.simulation import simulate
from closed_loops import setup

SPRING_DOMAIN = np.array([[0.5, 1.3], [-0.9, -0.1]])


def test_constant_input_equals_the_open_loop_law_through_the_simulator() -> None:
    u = [0.4, -0.2]
    system, syn, report, ctrl = setup("spring_mechanism", [{"t": 0.0, "q_d": [0.9, -0.5]}],
                                      {"k_p": 200.0, "k_d": 10.0, "k_i": 200.0, "gamma": 1.0}, "open_loop",
                                      SPRING_DOMAIN, {"u": u})
    q0, qd0 = np.asarray(system.reference, dtype=float), np.zeros(system.n)
    solver = {"rtol": 1e-8, "atol": 1e-10, "output_dt": 0.02}
    tr = integrate(system, lambda t, q, qd: np.array(u), q0, qd0, (0.0, 1.0), rtol=1e-8, atol=1e-10,
                   output_dt=0.02)
    r = simulate(system, ctrl, report.schedule, "closed_form", syn.y, q0, qd0, 1.0, solver, progress=False)
    assert tr.status == r.status == "success" and tr.t.size == 51
    assert np.max(np.abs(tr.q - tr.q[0])) > 1e-3  # it moved
    np.testing.assert_array_equal(tr.t, r.t)
    np.testing.assert_array_equal(tr.q, r.q)
    np.testing.assert_array_equal(tr.qdot, r.qdot)
    assert (tr.steps, tr.nfev, tr.njev, tr.jac_fev) == (r.steps, r.nfev, r.njev, r.jac_fev)
    with pytest.raises(ConfigError):
        integrate(system, lambda t, q, qd: np.array(u), q0, qd0, (0.0, -1.0))
