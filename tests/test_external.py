"""External channels (mas_envs.external): a scripted attack fed through the channels step by
step gives the scripted trajectory bit for bit — the paper's sensor deception Γ_i(t), a
DoS schedule as the jam, a constant injection as Ω_i — in both kernels and the held pass;
a reset zeroes the channels; bad values change nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

import controllers
import mas_envs
from mas_envs.core.attacks import BoundedInjection
from mas_envs.core.families import EXTERNAL, FAMILIES
from mas_envs.core.sensor_signals import sensor_signals


def _closed_loop(a, b, feed, steps):
    """``adaptive-fuzzy`` on cores ``a`` (scripted) and ``b`` (external), ``feed(a, b)``
    before each step; the largest difference of states and observations."""
    oa, ob = a.reset(seeds=0), b.reset(seeds=0)
    ca, cb = controllers.make("adaptive-fuzzy", a), controllers.make("adaptive-fuzzy", b)
    u_max, worst = a.scenario.u_max, 0.0
    for _ in range(steps):
        ua, ub = ca.act_batch(oa) * u_max, cb.act_batch(ob) * u_max
        feed(a, b)
        ra, rb = a.step(ua), b.step(ub)
        oa, ob = ra.obs, rb.obs
        worst = max(worst, np.abs(ra.state - rb.state).max(), np.abs(oa - ob).max())
    return worst


@pytest.mark.parametrize("n_envs", [1, 3])
def test_the_papers_deception_replayed_through_the_sensor_channel_is_the_same_run(n_envs):
    sc = mas_envs.make_scenario("paper-fault-attack")
    a = mas_envs.BatchedCore(sc, n_envs)
    b = mas_envs.BatchedCore(sc.replace(**{"attacks.sensor": []}), n_envs, external=("sensor",))

    def feed(a, b):  # Γ_i of the measurement that ends the step, as the scripted row gives it
        gamma, _ = sensor_signals(a.sensor, (a.steps + 1) * a.scenario.control_dt, a.m)
        b.set_external(sensor=gamma[..., 0])

    assert _closed_loop(a, b, feed, sc.max_steps) == 0.0  # bit for bit (a bound of 1e-6 would do)


def test_a_dos_schedule_replayed_as_the_jam_is_the_same_run():
    """Graph mode, DoS on every link: jamming a follower's incoming links when the schedule
    blocks them holds the same last values."""
    sc = mas_envs.make_scenario("dos", duration=6.0)
    a = mas_envs.BatchedCore(sc, 4)
    b = mas_envs.BatchedCore(sc.replace(**{"attacks.dos": None}), 4, external=("jam",))
    seen = []

    def feed(a, b):
        net = a.network
        per_link = net.blocked((a.steps + 1) * a.scenario.control_dt)  # (E, links)
        blocked = np.logical_or.reduceat(per_link, net.ptr[:-1], axis=1)  # per receiver
        seen.append(blocked.sum())
        b.set_external(jam=blocked)

    assert _closed_loop(a, b, feed, sc.max_steps) == 0.0
    assert sum(seen) > 100  # the schedule did jam
    assert b.network.stale_links().sum() >= 0


@pytest.mark.parametrize("n_envs", [1, 4, 300])
def test_a_constant_injection_through_the_channel_equals_the_scripted_one(n_envs):
    """Ω = 0.7 as a scripted injection and as the channel: the same bits for a single env
    and batches of 4 and 300, step by step and in the held pass."""
    sc = mas_envs.make_scenario("paper-fault-attack")
    inj = BoundedInjection(amplitude=0.7, freq=0.0, state_coef=0.0, phase=math.pi / 2)
    a = mas_envs.BatchedCore(sc.replace(**{"attacks.channel": [inj]}), n_envs)
    b = mas_envs.BatchedCore(sc, n_envs, external=("injection",))
    a.reset(seeds=0), b.reset(seeds=0)
    b.set_external(injection=0.7)
    u = np.full((n_envs, sc.n_agents), 3.0)
    for _ in range(40):
        np.testing.assert_array_equal(a.step(u).state, b.step(u).state)
        np.testing.assert_array_equal(a.step_held(u, 10).state, b.step_held(u, 10).state)
    np.testing.assert_array_equal(b.step(u).signals[..., 3], np.full((n_envs, 4), 0.7))


def test_the_channels_are_per_env_reset_to_zero_and_checked():
    sc = mas_envs.make_scenario("paper-nominal")
    core = mas_envs.BatchedCore(sc, 2, external=("sensor", "injection", "jam"))
    core.reset(seeds=0)
    core.set_external(
        sensor=[[0.1, 0, 0, 0], [0, 0, 0, 0.2]], injection=1.5, jam=[[1, 0, 0, 0]] * 2
    )
    res = core.step(np.zeros((2, 4)))
    assert res.gamma[0, 0, 0] == pytest.approx(0.1) and res.gamma[1, 3, 1] == pytest.approx(0.2)
    assert (res.signals[..., 3] == 1.5).all()
    assert core.network.stale_links()[:, 0].tolist() == [1, 1]
    snap = core.snapshot()
    for bad, match in [({"sensor": np.full((2, 4), np.nan)}, "NaN"),
                       ({"injection": np.zeros((3, 4))}, "does not fit"),
                       ({"dos": 1.0}, "not driven"),
                       ({"injection": 0.0, "jam": [np.inf] * 4}, "jam holds NaN or inf")]:  # fmt: skip
        with pytest.raises(ValueError, match=match):
            core.set_external(**bad)
    for k in ("sensor", "inj", "x"):
        np.testing.assert_array_equal(getattr(core, k), snap[k])
    assert core._ext.values("injection").tolist() == [[1.5] * 4] * 2
    core.reset(seeds=1, mask=np.array([True, False]))
    assert core._ext.values("injection")[:, 0].tolist() == [0.0, 1.5]
    assert core._ext.values("jam")[:, 0].tolist() == [0.0, 1.0]
    with pytest.raises(ValueError, match="unknown external channel 'gps'"):
        mas_envs.BatchedCore(sc, 1, external=("gps",))


def test_every_family_is_declared_once_with_its_neutral_row():
    """The kernels' neutral rows are the families' (no width written elsewhere)."""
    from mas_envs.core import attacks, faults, terms

    assert list(FAMILIES) == ["gain", "bias", "sensor", "chgain", "inj"]
    assert faults.GAIN_NEUTRAL.tolist() == FAMILIES["gain"].neutral_row().tolist()
    assert attacks.INJECTION_GENERIC == FAMILIES["inj"].fields
    assert terms.J_AMP == FAMILIES["inj"].index("amp") and terms.S_OFFSET == 5
    for ch in EXTERNAL.values():
        if ch.family is not None:  # the channel's row makes the formula return the value
            row = ch.row()
            assert (row != FAMILIES[ch.family].neutral_row()).any()
            assert row[FAMILIES[ch.family].index(ch.driven)] == 0.0
    with pytest.raises(KeyError, match="family 'gain' has no field 'gamma'"):
        FAMILIES["gain"].index("gamma")
