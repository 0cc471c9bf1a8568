"""The DoS attack (mas_envs/core/dos.py): the lookup of the drawn intervals."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("duty, mean", [(0.9, 0.01), (0.3, 0.3), (0.05, 0.01), (0.5, 0.05)])
def test_dos_lookup_by_bisection_equals_the_scan(duty, mean):
    """The O(log K) lookup of drawn (sorted, disjoint) DoS intervals gives the scan's answer at
    random times and exactly at interval starts and ends (half-open windows)."""
    from mas_envs.core.dos import DoSAttack, dos_blocked, intervals_ordered

    rng = np.random.default_rng(7)
    iv = DoSAttack(duty_cycle=duty, mean_duration=mean).draw_intervals(32, 2, 20.0, rng)
    assert intervals_ordered(iv)
    times = [rng.uniform(0, 21, 32) for _ in range(200)]
    for j in range(0, iv.shape[2], max(1, iv.shape[2] // 20)):
        for side in (0, 1):
            t = iv[:, 0, j, side].copy()
            times.append(np.where(np.isfinite(t), t, 1.0))
    for t in times:
        np.testing.assert_array_equal(dos_blocked(iv, t, True), dos_blocked(iv, t, False))
    overlapping = np.array([[[[0.0, 2.0], [1.0, 3.0]]]])
    assert not intervals_ordered(overlapping)
