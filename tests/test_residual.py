"""The residual policy (training/residual.py): ``clip(a_ctl + s·a_rl, -1, 1)`` as the VecEnv's
``action_transform`` — a zero correction is the analytic controller's rollout, a correction
moves the command by at most ``s·u_max`` — its argument errors, and a residual run trained
through the CLI, loaded and acting."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cli.main import main  # noqa: E402
from evaluation.rollout import rollout  # noqa: E402
from mas_envs import make_scenario  # noqa: E402
from mas_envs.envs.vec_env import MultiAgentVecEnv  # noqa: E402
from tests.conftest import SCENARIO, SLOTS, E  # noqa: E402
from tests.helpers import short_config, write_config  # noqa: E402
from training.policy import load_policy  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# ------------------------------------------------------------------ residual mode of the VecEnv
def test_residual_mode_with_zero_correction_reproduces_the_analytic_rollout():
    from evaluation.rollout import rollout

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
