"""The schedule's active-target index: one function for a time and for an array of times."""

import numpy as np

from collocate.control.contract import Schedule, Target, active_index


def test_active_index_for_times_and_arrays_of_times():
    starts = (0.0, 2.0, 4.0)
    assert [active_index(starts, t) for t in (-1.0, 0.0, 1.999, 2.0, 3.0, 4.0, 1e9)] == [0, 0, 0, 1, 1, 2, 2]
    assert isinstance(active_index(starts, 2.0), int)
    t = np.array([[0.0, 2.0], [3.9, 4.0]])
    np.testing.assert_array_equal(active_index(starts, t), [[0, 1], [1, 2]])
    z = np.zeros(1)
    sched = Schedule(tuple(Target(t_start=s, theta_ad=z + s, theta_ud=z, q_d=z, u_ff=z) for s in starts))
    assert sched.starts == starts and sched.index(2.5) == 1 and sched.active(5.0).theta_ad[0] == 4.0
    assert sched.targets[0].kind == "theta_a" and sched.targets[0].q_requested is None
