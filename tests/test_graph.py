"""The communication graph (mas_envs/core/graph.py): a graph without a spanning tree rooted at
the leader names the followers that cannot be reached."""

from __future__ import annotations

import pytest

from mas_envs import ScenarioError, make_scenario


def test_graph_without_spanning_tree_names_unreachable_followers():
    # follower 1 pinned, receives from nobody; 3 and 4 only listen to each other; 2 listens to 1
    adj = [[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]]
    with pytest.raises(ScenarioError, match=r"spanning tree.*follower_3, follower_4") as exc:
        make_scenario("paper-nominal", **{"graph.adjacency": adj})
    assert "follower_2" not in str(exc.value) and "follower_1" not in str(exc.value)
    # no pinned follower at all: everyone unreachable
    with pytest.raises(ScenarioError, match=r"follower_1, follower_2, follower_3, follower_4"):
        make_scenario("paper-nominal", **{"graph.pinning": [0, 0, 0, 0]})
    # the same graph with follower 3 pinned is fine
    sc = make_scenario("paper-nominal", **{"graph.adjacency": adj, "graph.pinning": [1, 0, 1, 0]})
    assert sc.graph.matrices(4)[1].tolist() == [1, 0, 1, 0]
