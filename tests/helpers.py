"""Assertions shared by several test modules."""

from __future__ import annotations

import numpy as np


def assert_same_snapshot(s1: dict, s2: dict) -> None:
    """Two ``BatchedCore.snapshot()`` s are identical (arrays, generators, network buffers)."""
    assert s1.keys() == s2.keys()
    for k in s1:
        if k == "rngs":
            assert [g.bit_generator.state for g in s1[k]] == [g.bit_generator.state for g in s2[k]]
        elif k == "network":
            for nk, v in s1[k].items():
                if isinstance(v, np.ndarray):
                    np.testing.assert_array_equal(v, s2[k][nk], err_msg=nk)
                else:
                    assert v == s2[k][nk], nk
        else:
            np.testing.assert_array_equal(s1[k], s2[k], err_msg=k)
