"""training.evaluation.episodes.Recorder: its time-first record, read time-last, gives exactly the arrays
that writing every step time-last in place gives (steps written at once or kept in blocks, across
block boundaries, a partial last block, an estimate that first appears mid-block, and an episode
batch that stops early when every env diverged)."""

import numpy as np
import pytest

import mas_envs
from mas_envs.batched import FAULT_SIGNALS, SIGNALS
from training.evaluation import episodes
from training.evaluation.episodes import Recorder, drive, start_episodes


def _naive(core, obs, x0, gamma0, results, estimates, n_steps=None):
    """Every step written time-last in place: the definition the Recorder must reproduce
    (``n_steps`` samples; the steps after ``results`` keep the fill)."""
    E, N, m, T = core.n_envs, core.n_agents, core.m, n_steps or len(results)
    out = {
        "output": np.full((E, N, T + 1), np.nan), "state": np.full((E, N, m, T + 1), np.nan),
        "x_measured": np.full((E, N, m, T + 1), np.nan),
        "sensor_gain": np.zeros((E, N, m, T + 1)), "u_commanded": np.zeros((E, N, T)),
        "u_applied": np.zeros((E, N, T)), "reward": np.zeros((E, N, T)),
        "fault_signals": np.zeros((E, N, len(FAULT_SIGNALS), T)),
    }  # fmt: skip
    xs, cols = core.layout["x_measured"], [SIGNALS[n] for n in FAULT_SIGNALS]
    out["output"][..., 0], out["state"][..., 0] = x0[..., 0], x0
    out["x_measured"][..., 0] = obs[..., xs].astype(float)
    out["sensor_gain"][..., 0] = gamma0
    est = {}
    alive = np.ones(E, bool)
    for k, res in enumerate(results):
        newly = res.diverged & alive
        alive = alive & ~res.diverged
        keep = alive | newly
        out["u_commanded"][..., k], out["u_applied"][..., k] = res.u_commanded, res.u_applied
        out["output"][..., k + 1] = np.where(keep[:, None], res.state[..., 0], np.nan)
        out["state"][..., k + 1] = np.where(keep[:, None, None], res.state, np.nan)
        obs_x = res.obs[..., xs].astype(float)
        out["x_measured"][..., k + 1] = np.where(alive[:, None, None], obs_x, np.nan)
        out["sensor_gain"][..., k + 1] = res.gamma
        out["reward"][..., k] = res.reward
        out["fault_signals"][..., k] = res.signals[..., cols]
        for key, val in estimates[k].items():
            est.setdefault(key, np.full(np.shape(val) + (T,), np.nan))[..., k] = val
    return out, est


# PREFAULT_MIN_BYTES 0: every array filled by two threads when allocated (as at E = 1024)
@pytest.mark.parametrize("prefault", [None, 0])
@pytest.mark.parametrize("keep_max_envs", [0, 64])  # each step written at once / kept
@pytest.mark.parametrize("block", [7, 128])
def test_the_record_gives_the_time_last_arrays(monkeypatch, block, keep_max_envs, prefault):
    if prefault is not None:
        monkeypatch.setattr(episodes, "PREFAULT_MIN_BYTES", prefault)
    monkeypatch.setattr(episodes, "BLOCK", block)
    monkeypatch.setattr(episodes, "KEEP_MAX_ENVS", keep_max_envs)
    sc = mas_envs.make_scenario("severe-fault", duration=3.0)
    core = mas_envs.BatchedCore(sc, 3)
    pol, k_hold, obs = start_episodes("adaptive-fuzzy", core, [0, 1, 2])
    x0, gamma0 = core.x.copy(), core.measured()[1]
    rec = Recorder(core, obs, sc.max_steps)
    results, estimates = [], []
    for k, res in drive(pol, core, obs, k_hold, sc.max_steps):
        # an estimate that appears mid-block (step 150) and a copy of the policy's own
        est = {"rho_hat": np.array(pol.estimates["rho_hat"])}
        if k >= 150:
            est["late"] = np.full((3, core.n_agents), float(k))
        if k % 50 != 7:  # an estimate missing from some steps after it first appeared: NaN
            est["gappy"] = np.full((3, core.n_agents), -float(k))
        est["reward"] = np.full((3, core.n_agents), 2.0 * k)  # an estimate named as a record
        rec.add(k, res, est)
        results.append(res)
        estimates.append(est)
    assert len(results) == sc.max_steps == 300
    want, want_est = _naive(core, obs, x0, gamma0, results, estimates)
    for name, arr in want.items():
        got = getattr(rec, name)
        assert got.shape == arr.shape, name
        assert np.moveaxis(got, -1, 0).flags.c_contiguous, name  # one step: one contiguous write
        np.testing.assert_array_equal(got, arr, err_msg=name)
    assert sorted(rec.estimates) == ["gappy", "late", "reward", "rho_hat"]
    for key, arr in want_est.items():
        np.testing.assert_array_equal(rec.estimates[key], arr, err_msg=key)
    assert np.isnan(rec.estimates["late"][..., :150]).all()
    assert (
        np.isnan(rec.estimates["gappy"][..., 57]).all() and rec.estimates["gappy"][0, 0, 58] == -58
    )


@pytest.mark.parametrize("prefault", [None, 0])
@pytest.mark.parametrize("keep_max_envs", [0, 64])
def test_a_batch_that_diverges_keeps_its_fill(monkeypatch, keep_max_envs, prefault):
    """drive stops once every env diverged; the samples after that keep NaN / 0."""
    if prefault is not None:
        monkeypatch.setattr(episodes, "PREFAULT_MIN_BYTES", prefault)
    monkeypatch.setattr(episodes, "BLOCK", 16)
    monkeypatch.setattr(episodes, "KEEP_MAX_ENVS", keep_max_envs)
    sc = mas_envs.make_scenario("paper-nominal", duration=2.0)
    core = mas_envs.BatchedCore(sc, 2)
    obs = core.reset(seeds=[0, 1])
    x0, gamma0 = core.x.copy(), core.measured()[1]
    rec = Recorder(core, obs, sc.max_steps)

    class Push:  # full positive command: the plant leaves its bounds within the episode
        def act_batch(self, o):
            return np.ones(o.shape[:2], np.float32)

    results = []
    for k, res in drive(Push(), core, obs, 1, sc.max_steps):
        rec.add(k, res)
        results.append(res)
    n = len(results)
    assert n < sc.max_steps, "the test needs a batch that diverges inside the episode"
    want, _ = _naive(core, obs, x0, gamma0, results, [{}] * n, sc.max_steps)
    for name, arr in want.items():
        np.testing.assert_array_equal(getattr(rec, name), arr, err_msg=name)
    assert (rec.divergence.step > 0).all()
    assert np.isnan(rec.output[..., n + 1 :]).all() and np.isnan(rec.state[..., n + 1 :]).all()
    assert (rec.u_commanded[..., n:] == 0).all() and (rec.reward[..., n:] == 0).all()
    assert np.isfinite(rec.output[..., : rec.divergence.step.min() + 1]).all()


def test_steps_out_of_order_are_rejected_and_change_nothing():
    sc = mas_envs.make_scenario("paper-nominal", duration=0.1)
    core = mas_envs.BatchedCore(sc, 2)
    obs = core.reset(seeds=[0, 1])
    rec = Recorder(core, obs, sc.max_steps)
    res = core.step(np.zeros((2, core.n_agents)))
    rec.add(0, res)
    before = rec.output.copy()
    with pytest.raises(ValueError, match="got step 2, expected 1"):
        rec.add(2, core.step(np.zeros((2, core.n_agents))))
    np.testing.assert_array_equal(rec.output, before)


def test_stack_of_kept_steps_is_numpy_stack():
    """The record's stack of kept steps (concatenated and reshaped when every step has one
    shape) is ``np.stack``: the same values, dtype and shape, strided views included; other
    inputs go to ``np.stack`` itself, which names a shape mismatch."""
    rng = np.random.default_rng(0)
    base = rng.normal(size=(5, 3, 4))
    cases = [
        [rng.normal(size=(2, 4)) for _ in range(5)],
        [base[k, :, 1] for k in range(5)],  # strided views
        [rng.normal(size=(1, 4, 2)).astype(np.float32) for _ in range(3)],
        [np.float64(k) for k in range(4)],  # 0-d: np.stack's own path
    ]
    for arrays in cases:
        got, want = episodes._stack(arrays), np.stack(arrays)
        assert got.shape == want.shape and got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match="same shape"):
        episodes._stack([np.zeros((2, 4)), np.zeros((1, 4)), np.zeros((3, 4))])
