"""adaptive-fuzzy-predictive: the leader model it fits, its prediction while the link is held,
and the law it leaves unchanged while the link delivers (controllers/reference_predictor.py)."""

import numpy as np
import pytest

import controllers
import mas_envs
from controllers.reference_predictor import ReferencePredictor
from mas_envs.adversary import make_budget
from training.evaluation.attack_runs import run_attack
from training.scripted_attacks import scripted_attacks


def _cosine(t, a=0.5, w=0.5, c=0.0):
    return np.stack([c + a * np.cos(w * t), -a * w * np.sin(w * t), -a * w * w * np.cos(w * t)], -1)


@pytest.mark.parametrize("offset", [0.0, 0.3])
def test_prediction_of_a_held_cosine_is_the_cosine(offset):
    """Fresh samples for 10 s, then the value of t = 10 s held: the prediction over the next
    6 s equals y_r, ẏ_r, ÿ_r of the cosine (an offset included) to 1e-6."""
    pred = ReferencePredictor(1, 2, 2)
    for t in np.arange(0.0, 10.0 + 1e-9, 0.01):
        ref = np.broadcast_to(_cosine(np.array(t), c=offset), (1, 2, 3))
        out = pred(np.full((1, 2), t), ref)
        assert out is ref  # fresh: passed through
    held = _cosine(np.array(10.0), c=offset)
    for t in np.arange(10.01, 16.0, 0.01):
        out = pred(np.full((1, 2), t), np.broadcast_to(held, (1, 2, 3)))
        np.testing.assert_allclose(out[0, 0], _cosine(np.array(t), c=offset), atol=1e-6)


def test_leader_at_rest_is_predicted_at_rest():
    pred = ReferencePredictor(1, 1, 2)
    ref = np.array([[[0.7, 0.0, 0.0]]])
    for t in np.arange(0.0, 3.0, 0.01):
        out = pred(np.full((1, 1), t), ref)
    np.testing.assert_allclose(out, ref)


def test_order_one_is_refused():
    with pytest.raises(ValueError, match="order m >= 2"):
        ReferencePredictor(1, 1, 1)


def test_same_actions_as_adaptive_fuzzy_while_the_link_delivers():
    core = mas_envs.BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 2)
    obs = core.reset(seeds=[1, 2])
    a, b = (
        controllers.make("adaptive-fuzzy", core),
        controllers.make("adaptive-fuzzy-predictive", core),
    )
    for _ in range(600):  # the paper's scenario has no DoS: every reference is fresh
        ua, ub = a.act_batch(obs), b.act_batch(obs)
        np.testing.assert_array_equal(ua, ub)
        obs = core.step(ua).obs


def test_late_jam_of_the_leader_link_is_harmless_to_the_predictive_law():
    """The scripted late jam (the last 20 % of the episode): adaptive-fuzzy tracks the held
    reference (median SSE about 0.38 against 0.08 unattacked); the predictive law stays within
    10 % of its unattacked error."""
    b = make_budget("full")
    jam = scripted_attacks(b, 20.0)["jam:late"]
    seeds = list(range(10000, 10006))
    sse = {}
    for d in ("adaptive-fuzzy", "adaptive-fuzzy-predictive"):
        for name, attack in (("none", None), ("jam", jam)):
            m = run_attack(attack, d, b, "paper-fault-attack", seeds, 10, random_init=True)
            assert not m["diverged"].any()
            sse[d, name] = float(np.median(m["steady_state_error"]))
    assert sse["adaptive-fuzzy", "jam"] > 3 * sse["adaptive-fuzzy", "none"]
    assert sse["adaptive-fuzzy-predictive", "jam"] < 1.1 * sse["adaptive-fuzzy-predictive", "none"]
