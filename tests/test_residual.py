"""The residual policy (training/residual.py): ``clip(a_ctl + s·a_rl, -1, 1)`` as the VecEnv's
``action_transform`` — a zero correction is the analytic controller's rollout, a correction
moves the command by at most ``s·u_max`` — its argument errors, and a residual run trained
through the CLI, loaded and acting."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from mas_envs import make_scenario  # noqa: E402
from mas_envs.integrations.vec_env import MultiAgentVecEnv  # noqa: E402
from tests.conftest import SCENARIO, SLOTS, E  # noqa: E402
from tests.helpers import short_config, write_config  # noqa: E402
from training.cli.main import main  # noqa: E402
from training.evaluation.rollout import rollout  # noqa: E402
from training.policy import load_policy  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# ------------------------------------------------------------------ residual mode of the VecEnv
def test_residual_mode_with_zero_correction_reproduces_the_analytic_rollout():
    from training.evaluation.rollout import rollout

    sc = make_scenario("paper-fault-attack", duration=3.0)  # 300 control steps
    venv = _residual_venv(sc)
    recorded = []
    step = venv.core.step

    def spy(u, advance=None):
        res = step(u, advance)
        recorded.append(res.u_commanded.copy())
        return res

    venv.core.step = spy
    venv.seed(7)
    venv.reset()
    for k in range(sc.max_steps):
        _, _, dones, infos = venv.step(np.zeros((SLOTS, 1), np.float32))
        assert dones.all() == (k == sc.max_steps - 1)
    assert infos[0]["TimeLimit.truncated"] is True
    u_vec = np.stack(recorded, axis=-1)  # (E, N, T)
    ref = rollout("adaptive-fuzzy", sc, [7, 8])
    assert u_vec.shape == ref.u_commanded.shape
    assert np.abs(ref.u_commanded).max() > 1.0  # the controller does act
    np.testing.assert_allclose(u_vec, ref.u_commanded, rtol=0, atol=1e-6)
    # a correction changes the commanded input by at most residual_scale·u_max
    venv2 = _residual_venv(sc)
    venv2.seed(7)
    venv2.reset()
    venv2.step(np.ones((SLOTS, 1), np.float32))
    delta = venv2.core.u_prev * sc.u_max - ref.u_commanded[..., 0]
    assert np.all(delta >= -1e-5) and np.all(delta <= 0.2 * sc.u_max + 1e-5) and np.any(delta > 1.0)


def _residual_venv(sc, scale=0.2, controller="adaptive-fuzzy"):
    from training.residual import ResidualPolicy

    venv = MultiAgentVecEnv(sc, n_envs=E)
    venv.action_transform = ResidualPolicy.make(controller, venv.core, scale, n_envs=E)
    return venv


def test_residual_mode_rejects_bad_arguments():
    sc = make_scenario("paper-fault-attack")
    with pytest.raises(ValueError, match="residual_scale"):
        _residual_venv(sc, scale=0.0)
    with pytest.raises(ValueError, match="did you mean 'adaptive-fuzzy'"):
        _residual_venv(sc, controller="adaptive-fuzy")
    with pytest.raises(TypeError, match="action_transform must have compose"):
        MultiAgentVecEnv(sc, n_envs=1, action_transform=object())


# ------------------------------------------------------------------------------- a residual run
@pytest.mark.slow
def test_residual_run_trains_loads_and_acts(tmp_path):
    import controllers
    import mas_envs

    cfg = write_config(tmp_path / "res.yaml", **short_config(eval_freq=10_000).to_dict())
    out = tmp_path / "residual"
    argv = ["train", "--config", str(cfg), "--residual", "adaptive-fuzzy", "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    pol = load_policy(out)
    assert pol.config.residual == "adaptive-fuzzy" and pol.config.residual_scale == 0.2
    core = mas_envs.BatchedCore(mas_envs.make_scenario(SCENARIO), 2)
    obs = core.reset(seeds=[0, 1])
    pol.reset()
    a = pol.act_batch(obs)
    ctl = controllers.make("adaptive-fuzzy", core, n_envs=2)
    ctl.reset()
    base = ctl.act_batch(obs)
    # the action is the controller's plus a correction of at most residual_scale
    assert a.shape == (2, 4) and np.all(np.abs(a) <= 1)
    assert np.all(np.abs(a - base) <= 0.2 + 1e-6)
    assert set(pol.estimates) == set(ctl.estimates) != set()
    run = rollout(pol, mas_envs.make_scenario(SCENARIO, duration=3.0), [0])
    assert not run.diverged.any() and np.abs(run.u_commanded).max() > 0


# ------------------------------------------------------------------ the direction-margin gate
@pytest.mark.parametrize("name", ["exp-cos", "square-cos"])
def test_zero_distance_is_the_distance_to_the_nearest_zero_of_n(name):
    """Against the zeros of N found numerically (sign changes on a fine grid, and square-cos's
    κ = 0, which it touches), and its largest value ``max_zero_distance``."""
    from controllers.nussbaum import get_nussbaum

    fn = get_nussbaum(name)
    grid = np.linspace(-5.0, 5.0, 200_001)
    vals = fn(grid)
    crossing = np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))
    zeros = 0.5 * (grid[crossing] + grid[crossing + 1])
    if name == "square-cos":  # N = κ² cos κ touches 0 at κ = 0 without changing sign
        zeros = np.append(zeros, 0.0)
    kappa = np.random.default_rng(0).uniform(-4.0, 4.0, 500)
    expected = np.abs(kappa[:, None] - zeros[None, :]).min(axis=1)
    np.testing.assert_allclose(fn.zero_distance(kappa), expected, atol=1e-4)
    wide = np.linspace(-4.0, 4.0, 80_001)
    assert fn.zero_distance(wide).max() == pytest.approx(fn.max_zero_distance, abs=1e-3)


def _gated(sc, gate, n_envs=3):
    from mas_envs import BatchedCore
    from training.residual import ResidualPolicy

    core = BatchedCore(sc, n_envs)
    obs = core.reset(seeds=list(range(n_envs)))
    return core, obs, ResidualPolicy.make("adaptive-fuzzy-nussbaum", core, 0.2, n_envs, gate=gate)


def test_the_gate_scales_the_correction_by_the_laws_direction_margin():
    """g = clip((δ − off) / (on − off), 0, 1) with δ the margin after the law's step: no
    correction at a margin below ``off``, all of it above ``on``, linear in between."""
    sc = make_scenario("reversed-direction")
    gate = (0.25, 0.45)
    a_rl = np.random.default_rng(1).uniform(-1, 1, (3, sc.n_agents))
    _, _, gated = _gated(sc, gate)
    # set κ so that after the first step the margins span the three regimes
    gated.base.kappa[...] = np.array([[0.0, -0.62, -0.9, 1.0]])[:, : sc.n_agents]
    _, obs2, ref = _gated(sc, None)
    ref.base.kappa[...] = gated.base.kappa
    base = ref.base.act_batch(obs2)
    margin = ref.base.direction_margin()
    a = gated.compose(obs2, a_rl)
    g = np.clip((margin - 0.25) / 0.2, 0, 1)
    np.testing.assert_allclose(a, np.clip(base + 0.2 * g * a_rl, -1, 1), atol=1e-6)
    assert (g == 0).any() and (g == 1).any() and ((g > 0) & (g < 1)).any()
    assert not np.allclose(a[g > 0], base[g > 0], atol=1e-3)  # the correction shows where open
    far = margin >= 0.45
    np.testing.assert_allclose(a[far], np.clip(base + 0.2 * a_rl, -1, 1)[far], atol=1e-6)
    np.testing.assert_allclose(a[margin <= 0.25], base[margin <= 0.25], atol=1e-6)


def test_the_gate_is_rejected_without_a_nussbaum_base_or_with_a_bad_window():
    from training.config import TrainConfig, TrainConfigError
    from training.residual import ResidualPolicy

    sc = make_scenario("paper-fault-attack")
    core = MultiAgentVecEnv(sc, n_envs=1).core
    with pytest.raises(ValueError, match="needs a base law with a Nussbaum gain; adaptive-fuzzy"):
        ResidualPolicy.make("adaptive-fuzzy", core, 0.2, 1, gate=(0.25, 0.45))
    for bad in ([0.5, 0.4], [-0.1, 0.2], [0.1], "0.1"):
        with pytest.raises((ValueError, TypeError), match="residual_gate"):
            TrainConfig.from_dict({"residual": "adaptive-fuzzy-nussbaum", "residual_gate": bad})
    with pytest.raises(TrainConfigError, match="residual_gate needs a residual"):
        TrainConfig(residual_gate=(0.25, 0.45))
    # checked by the config itself, before a run writes anything
    with pytest.raises(TrainConfigError, match="Nussbaum gain; adaptive-fuzzy has none"):
        TrainConfig(residual="adaptive-fuzzy", residual_gate=(0.25, 0.45))
    with pytest.raises(TrainConfigError, match="would never open.*at most 1"):
        TrainConfig(residual="adaptive-fuzzy-nussbaum", residual_gate=(1.0, 2.0))
    for bad in ((0.0, float("inf")), (float("nan"), 0.5), "12"):
        with pytest.raises(TrainConfigError, match="two finite numbers"):
            TrainConfig(residual="adaptive-fuzzy-nussbaum", residual_gate=bad)
    cfg = TrainConfig.from_dict({"residual": "adaptive-fuzzy-nussbaum", "residual_gate": [0, 1]})
    assert cfg.residual_gate == (0.0, 1.0) and TrainConfig.from_dict(cfg.to_dict()) == cfg
