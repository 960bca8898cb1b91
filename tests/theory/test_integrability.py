"""Integrability check (Sec. III, eqs. (3)-(4)) on the paper's examples and on edge cases."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from collocate.theory.fd_symmetry import symmetry_test
from collocate.theory.integrability import check_system
from collocate.theory.rank import rank_report, select_actuated_rows
from collocate.theory.zero_decision import decide_zero_batch, probe_nonzero, trig_polynomial_zero
from symbolic_systems import make_system, pcc, q1, q2, satellite, spring_mechanism, tendon_finger


# ------------------------------------------------------------------------------ paper examples


def test_satellite_column_two_fails_on_pair_q1_q2() -> None:
    res = check_system(satellite())
    assert res.actuation == "fully" and not res.collocated
    c1, c2 = res.columns
    assert c1.integrable and c1.decided_by == "symbolic" and c1.symbolic_status == "zero"
    assert not c2.integrable and c2.decided_by == "symbolic" and c2.symbolic_status == "nonzero"
    assert len(c2.failing_pairs) == 1
    fp = c2.failing_pairs[0]
    assert (fp.j, fp.k, fp.coordinates) == (0, 1, ("r", "phi"))
    # ∂A_12/∂q_2 − ∂A_22/∂q_1 = 0 − 1 (eq. (4), Ex. 2)
    assert fp.residual == -1
    assert res.failing_columns == (1,)
    # finite differences agree: the asymmetry of column 2 is 1, far above tolerance
    assert c2.numeric is not None and not c2.numeric.symmetric
    assert abs(c2.numeric.max_asymmetry - 1.0) < 1e-6
    assert c1.numeric is not None and c1.numeric.symmetric


def test_satellite_numeric_only_finds_the_same_pair() -> None:
    for res in (check_system(satellite(), method="numeric"), check_system(satellite(symbolic=False))):
        c1, c2 = res.columns
        assert c1.integrable and c1.decided_by == "numeric"
        assert not c2.integrable and c2.decided_by == "numeric"
        assert [(p.j, p.k) for p in c2.failing_pairs] == [(0, 1)]
        assert abs(c2.failing_pairs[0].value - 1.0) < 1e-6 and c2.failing_pairs[0].residual is None
    assert check_system(satellite(symbolic=False)).columns[0].symbolic_status == "unavailable"
    assert check_system(satellite(), method="numeric").columns[0].symbolic_status == "skipped"


def test_spring_mechanism_collocated_and_rank_drops() -> None:
    res = check_system(spring_mechanism())
    assert res.actuation == "fully" and res.collocated
    assert all(c.integrable and c.decided_by == "symbolic" and c.symbolic_status == "zero" for c in res.columns)
    # numeric confirmation of the symbolic zeros, with a reported residual
    for c in res.columns:
        assert c.numeric is not None and c.numeric.symmetric and c.numeric.worst_ratio < 0.5
        assert c.numeric.relative_asymmetry < 1e-8
    assert res.full_rank_reference and res.rank.reference_rank == 2 and not res.rank.deficient
    # Ex. 3: det A = −l1 l2 s1 c12, so the rank drops on q1 ∈ {0, π} and q1 + q2 = ±π/2
    sing = np.array([[0.0, 0.3], [np.pi, -0.2], [0.4, np.pi / 2 - 0.4], [1.0, -np.pi / 2 - 1.0]])
    rep = rank_report(spring_mechanism(), sing)
    np.testing.assert_array_equal(rep.ranks, [1, 1, 1, 1])
    assert rep.deficient == (0, 1, 2, 3)
    assert rep.min_scaled_ratio < 1e-12
    regular = rank_report(spring_mechanism(), np.array([[1.0, 0.2], [2.0, -0.5]]))
    np.testing.assert_array_equal(regular.ranks, [2, 2])


def test_tendon_finger_overactuated_cor1() -> None:
    res = check_system(tendon_finger())
    assert res.actuation == "over" and res.collocated
    assert res.integrable_columns == (0, 1)
    # A_1 vanishes at q = −2 atan(a/b) and varies, A_2 = −R never does: the greedy choice by the worst
    # conditioning over the domain takes column 2 as A_a (Ex. 4: "either" choice gives (8))
    assert res.selected_columns == (1,) and res.other_columns == (0,)
    assert res.actuated_rows == (0,) and res.unactuated_rows == ()
    assert res.A_a_condition == 1.0  # a 1×1 A_a


@pytest.mark.parametrize("bodies", [2, 4])
def test_pcc_collocated_underactuated(bodies: int) -> None:
    sysm = pcc(bodies)
    res = check_system(sysm)
    assert res.actuation == "under" and res.n == 3 * bodies and res.m == 3
    assert res.collocated
    assert all(c.symbolic_status == "zero" and c.numeric.symmetric for c in res.columns)
    rows = res.actuated_rows
    assert len(rows) == 3 and set(rows) | set(res.unactuated_rows) == set(range(3 * bodies))
    # the chosen rows form a nonsingular A_a at the reference (Thm. 2, eq. (9))
    A_ref = sysm.actuation_matrix(sysm.reference)
    A_a = A_ref[list(rows), :]
    assert abs(np.linalg.det(A_a)) > 1e-8
    assert np.isfinite(res.A_a_condition) and res.A_a_condition == pytest.approx(np.linalg.cond(A_a))


def test_pcc_rank_drops_in_stretched_configuration() -> None:
    # Ex. 5: rank A < 3 when κ1 = κ2 = 0 and φ1 = φ2 + kπ
    sing = np.array([[0.0, 0.4, 0.01, 0.0, 0.4, 0.0], [0.0, 0.4 + np.pi, 0.0, 0.0, 0.4, -0.01]])
    rep = rank_report(pcc(2), sing)
    np.testing.assert_array_equal(rep.ranks, [2, 2])
    rep2 = rank_report(pcc(2), np.array([[0.0, 0.4, 0.0, 0.0, 0.9, 0.0]]))
    np.testing.assert_array_equal(rep2.ranks, [3])


# ------------------------------------------------------------------------------ decision paths


def test_residual_needing_trig_expansion_is_proven_zero() -> None:
    # column (q2 sin 2q1, sin² q1): residual sin 2q1 − 2 sin q1 cos q1, zero only after expand_trig
    A = sp.Matrix([[q2 * sp.sin(2 * q1)], [sp.sin(q1) ** 2]])
    s = make_system("trig", (q1, q2), A, {}, [[-1, 1], [-1, 1]], [0.1, 0.2])
    res = check_system(s)
    c = res.columns[0]
    assert c.integrable and c.decided_by == "symbolic" and c.symbolic_status == "zero"


def test_symbolic_timeout_falls_back_to_numeric() -> None:
    # column (q2 cos 2q1, sin q1 cos q1): residual cos 2q1 − cos² q1 + sin² q1 needs a proof, and a
    # zero budget leaves none (deterministic: small positive budgets round up to a 1 ms poll)
    A = sp.Matrix([[q2 * sp.cos(2 * q1)], [sp.sin(q1) * sp.cos(q1)]])
    s = make_system("trig", (q1, q2), A, {}, [[-1, 1], [-1, 1]], [0.1, 0.2])
    res = check_system(s, symbolic_timeout=0.0)
    c = res.columns[0]
    assert c.symbolic_status == "timeout" and c.decided_by == "numeric" and c.integrable
    assert res.collocated


def test_parameter_value_decides_integrability() -> None:
    # column (q2, c q1): ∂A_1/∂q2 − ∂A_2/∂q1 = 1 − c, integrable iff c = 1
    c = sp.Symbol("c")
    A = sp.Matrix([[q2], [c * q1]])
    ok = check_system(make_system("p1", (q1, q2), A, {c: 1.0}, [[-1, 1], [-1, 1]], [0, 0]))
    assert ok.collocated and ok.columns[0].symbolic_status == "zero"
    bad = check_system(make_system("p2", (q1, q2), A, {c: 2.0}, [[-1, 1], [-1, 1]], [0, 0]))
    assert not bad.collocated
    fp = bad.columns[0].failing_pairs[0]
    assert sp.simplify(fp.residual - (1 - c)) == 0 and abs(fp.value - 1.0) < 1e-12


def test_decide_zero_batch_statuses() -> None:
    x = sp.Symbol("x")
    exprs = [sp.Integer(0), sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1, x - 1e-40 * x**0, sp.exp(x) - 1]
    status, values, _ = decide_zero_batch(exprs, (x,), {}, np.array([[0.5, 2.0]]), timeout=5.0)
    assert status[0] == "zero" and status[1] == "zero"
    assert status[2] == "nonzero" and status[3] == "nonzero"
    assert values[3] > 0.5


def test_method_symbolic_requires_closed_form() -> None:
    with pytest.raises(ValueError, match="no symbolic model"):
        check_system(satellite(symbolic=False), method="symbolic")
    with pytest.raises(ValueError, match="method"):
        check_system(satellite(), method="magic")


def test_overactuated_greedy_skips_dependent_column() -> None:
    # n = 2, m = 3: column 1 = 2 × column 0, column 2 = (0, q2) independent and integrable
    A = sp.Matrix([[1, 2, 0], [0, 0, q2]])
    s = make_system("dep", (q1, q2), A, {}, [[-1, 1], [0.5, 2.0]], [0.0, 1.0])
    res = check_system(s)
    assert res.collocated and res.selected_columns == (0, 2) and res.other_columns == (1,)


def test_overactuated_not_enough_integrable_columns() -> None:
    # the only column independent of column 0 is (0, q1): not integrable
    A = sp.Matrix([[1, 2, 0], [0, 0, q1]])
    s = make_system("dep2", (q1, q2), A, {}, [[0.5, 2], [-1.0, 1.0]], [1.0, 0.0])
    res = check_system(s)
    assert res.integrable_columns == (0, 1)
    assert not res.collocated and len(res.selected_columns) == 1


def test_rank_deficient_everywhere_is_reported() -> None:
    A = sp.Matrix([[q1, q1], [1, 1]])  # two equal columns: rank 1 < 2 everywhere
    s = make_system("deficient", (q1, q2), A, {}, [[0.5, 2], [-1.0, 1.0]], [1.0, 0.0])
    res = check_system(s, samples=8)
    assert not res.full_rank_reference and res.rank.reference_rank == 1
    assert res.rank.deficient == tuple(range(8))
    assert any("rank" in msg for msg in res.reasons)


def test_row_selection_by_pivoted_qr() -> None:
    # underactuated n = 3, m = 1 column (0, 0, 1) plus tiny entries: the δ row must be chosen
    x, y, z = sp.symbols("x y z")
    A = sp.Matrix([[0], [0], [1]])
    s = make_system("rows", (x, y, z), A, {}, [[-1, 1]] * 3, [0, 0, 0])
    assert select_actuated_rows(s, s.reference) == (2,)
    res = check_system(s)
    assert res.actuated_rows == (2,) and res.unactuated_rows == (0, 1)


def test_check_is_deterministic() -> None:
    r1, r2 = check_system(spring_mechanism(), seed=5), check_system(spring_mechanism(), seed=5)
    np.testing.assert_array_equal(r1.rank.samples, r2.rank.samples)
    assert r1.columns[1].numeric.worst_ratio == r2.columns[1].numeric.worst_ratio


def test_symmetry_test_on_exact_jacobians() -> None:
    # J of column (q2, 0) is [[0, 1], [0, 0]]: asymmetry 1 at pair (0, 1); of (q2, q1) symmetric
    samples = np.zeros((3, 2))
    err = np.full((3, 2, 2), 1e-10)
    bad = symmetry_test(np.tile([[0.0, 1.0], [0.0, 0.0]], (3, 1, 1)), err, samples, np.ones(2))
    assert not bad.symmetric and bad.worst_pair == (0, 1) and bad.max_asymmetry == 1.0
    assert bad.relative_asymmetry == 1.0 and bad.pair_ratio[1, 0] == 0.0  # upper triangle only
    good = symmetry_test(np.tile([[0.0, 1.0], [1.0 + 1e-10, 0.0]], (3, 1, 1)), err, samples, np.ones(2))
    assert good.symmetric and good.worst_ratio < 1.0


def test_probe_undecidable_expression() -> None:
    f = sp.Function("f")
    nonzero, _ = probe_nonzero(f(q1) - q1, (q1,), {}, np.array([[0.3], [0.7]]))
    assert nonzero is None


def test_trig_polynomial_zero_decides_identities() -> None:
    x, y = sp.symbols("x y")
    k = sp.Symbol("k", positive=True)
    assert trig_polynomial_zero(sp.sin(x + y) - sp.sin(x) * sp.cos(y) - sp.cos(x) * sp.sin(y), (x, y))
    assert trig_polynomial_zero(sp.sin(2 * x) - 2 * sp.sin(x) * sp.cos(x), (x, y))
    assert trig_polynomial_zero(sp.sqrt(k) * (sp.sin(x) ** 2 + sp.cos(x) ** 2) - sp.sqrt(k), (x, y))
    assert trig_polynomial_zero((sp.sin(x) ** 2 - 1) / (y * sp.cos(x)) + sp.cos(x) / y, (x, y))
    assert trig_polynomial_zero(sp.sin(x) - sp.cos(x), (x, y)) is False
    assert trig_polynomial_zero(x * sp.sin(y) ** 2 - x + x * sp.cos(y) ** 2 + 1e-3, (x, y)) is False
    # dependent arguments (x/2 and x) or other functions of q: the method does not apply
    assert trig_polynomial_zero(sp.sin(x / 2) ** 2 - (1 - sp.cos(x)) / 2, (x, y)) is None
    assert trig_polynomial_zero(sp.exp(x) - sp.sin(y), (x, y)) is None
