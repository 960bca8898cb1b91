"""Rod.actuation_matrices (A at a stack of configurations, the check's finite differences in one call per
sample) equals Rod.actuation_matrix row by row, bit for bit, so check.h5 keeps its numbers."""

from __future__ import annotations

import numpy as np
import pytest

from collocate.core.numeric import sample_box
from collocate.models.registry import build_system
from shipped_systems import group_config, load, system_config


@pytest.mark.parametrize("name", ["soft_arm", "uniform_rod", "fluidic_rod", "pcc_soft"])
def test_a_stack_of_configurations_gives_each_a_bit_for_bit(name: str) -> None:
    system = load(name)
    Q = sample_box(system.domain, 12, seed=3, method="lhs")
    Q = np.vstack([Q, Q[:3] + 1e-7, np.asarray(system.reference, float)[None]])  # steps as small as the check's
    stacked = system.actuation_matrices(Q)
    rows = np.stack([system.actuation_matrix(q) for q in Q])
    assert stacked.shape == (len(Q), system.n, system.m)
    assert np.array_equal(stacked, rows)


def test_rerouted_actuators_too() -> None:
    system = build_system(system_config("soft_arm"), group_config("actuation", "helical_pair"))
    Q = sample_box(system.domain, 8, seed=5, method="lhs")
    assert np.array_equal(system.actuation_matrices(Q), np.stack([system.actuation_matrix(q) for q in Q]))
    assert system.actuation_matrices(Q[:0]).shape == (0, system.n, system.m)
