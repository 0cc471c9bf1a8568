"""Rollout recording (also of a controller held for k steps), saving and the `mas-envs compare` /
`simulate` commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

import controllers
import mas_envs
from mas_envs import make_scenario, parallel_env
from training.cli.main import build_parser, main
from training.evaluation.compare import PAPER_TABLE2
from training.evaluation.rollout import Rollout, rollout


def test_rollout_matches_parallel_env_step_by_step():
    """Seed s in the batched rollout = a ParallelEnv reset with seed s, bit for bit, on a
    scenario with random initial states and random fault/attack draws."""
    run = rollout("adaptive-fuzzy", "randomized", [4, 7])
    env = mas_envs.parallel_env("randomized")
    obs, _ = env.reset(seed=7)
    ctl = controllers.make("adaptive-fuzzy", env)
    errors, u = [], []
    while env.agents:
        obs, _, _, _, info = env.step(ctl.act(obs))
        errors.append([info[a]["tracking_error"] for a in env.possible_agents])
        u.append([info[a]["u_commanded"] for a in env.possible_agents])
    np.testing.assert_array_equal(np.array(errors).T, run.error[1, :, 1:])
    np.testing.assert_array_equal(np.array(u).T, run.u_commanded[1])


def test_rollout_records_and_round_trips(tmp_path):
    run = rollout("adaptive-fuzzy", "paper-fault-attack", 2)
    T = 2000
    assert run.t.shape == (T + 1,) and run.state.shape == (2, 4, 2, T + 1)
    assert run.u_commanded.shape == (2, 4, T) and run.signals["gain_fault"].shape == (2, 4, T)
    assert set(run.estimates) >= {"rho_hat", "zeta_hat", "z", "f_hat"}
    # ρ_1(t=0) = 1 + 0.3 sin(x_11(0)) with x_11(0) = 0.8 (paper fault, docs/model.md §3)
    assert run.signals["gain_fault"][0, 0, 0] == pytest.approx(1 + 0.3 * np.sin(0.8))
    gamma = run.signals["sensor_gain"][0, 0, 0]
    assert gamma[run.t < 10].max() == 0 and np.abs(gamma[(run.t > 10) & (run.t < 18)]).max() > 0.05
    path = run.save(tmp_path / "run.npz")
    back = Rollout.load(path)
    np.testing.assert_array_equal(back.state, run.state)
    assert back.policy == "adaptive-fuzzy" and back.scenario == run.scenario
    for k in run.metrics():
        np.testing.assert_array_equal(back.metrics()[k], run.metrics()[k])
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="cannot read a mas-envs rollout"):
        Rollout.load(tmp_path / "bad.npz")


@pytest.mark.parametrize("name", ["pd", "adaptive-fuzzy", "adaptive-fuzzy-nussbaum"])
def test_rollout_of_a_held_controller_equals_the_held_view(name):
    """rollout(..., decision_interval=k) asks the controller every k steps and holds its
    action: the same trajectory as stepping a view built with decision_interval=k."""
    k = 5
    sc = make_scenario("paper-fault-attack", duration=1.0)
    run = rollout(name, sc, [4], decision_interval=k)
    env = parallel_env(sc, decision_interval=k)
    ctl = controllers.make(name, env, decision_interval=k)
    obs, _ = env.reset(seed=4)
    x1 = []
    while env.agents:
        obs, _, _, _, infos = env.step(ctl.act(obs))
        x1.append([infos[a]["state"][0] for a in env.possible_agents])
    np.testing.assert_array_equal(run.state[0, :, 0, k::k], np.array(x1).T)
    # the action really is held: k equal commands per decision
    u = run.u_commanded[0]
    np.testing.assert_array_equal(u[:, :k], np.repeat(u[:, :1], k, axis=1))
    assert not np.array_equal(u[:, 0], u[:, k])


def test_diverged_seed_gives_inf_metrics():
    sc = mas_envs.make_scenario("reversed-direction")
    run = rollout("pd", sc, [0], record_estimates=False)
    m = run.metrics()
    assert run.diverged[0] and run.diverged_step[0] > 0
    assert np.isinf(m["team_settling_time"][0]) and np.isinf(m["team_steady_state_error"][0])


@pytest.mark.slow
def test_compare_command_writes_results(tmp_path):
    out = tmp_path / "cmp"
    rc = main(["compare", "--scenario", "paper-fault-attack", "--scenario", "paper-nominal",
               "--controllers", "adaptive-fuzzy,zero", "--seeds", "2", "--out", str(out), "--no-progress"])  # fmt: skip
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    entry = res["scenarios"]["paper-fault-attack"]["controllers"]["adaptive-fuzzy"]
    assert set(entry) >= {
        "settling_time",
        "steady_state_error",
        "control_effort",
        "iae",
        "itae",
        "rmse",
        "max_u",
    }
    assert len(entry["settling_time"]["per_seed"]) == 2
    # the same per-seed figures as a direct rollout of that seed
    direct = rollout("adaptive-fuzzy", "paper-fault-attack", [1], record_estimates=False).metrics()
    assert entry["steady_state_error"]["per_seed"][1] == pytest.approx(
        direct["team_steady_state_error"][0], rel=1e-12
    )
    assert (
        res["scenarios"]["paper-fault-attack"]["controllers"]["zero"]["settling_time"]["mean"]
        == "inf"
    )
    md = (out / "results.md").read_text()
    assert "reference, not measured" in md and "*6.2*" in md
    assert str(PAPER_TABLE2["proposed (paper)"]["steady_state_error"]) in md
    csv = (out / "results.csv").read_text().splitlines()
    assert csv[0].startswith("scenario,controller,metric,mean,std,seed_0,seed_1")
    figs = list((out / "figures").glob("*.png"))
    assert len(figs) >= 10
    assert (out / "runs" / "paper-fault-attack__adaptive-fuzzy.npz").exists()


def test_compare_rejects_unknown_controller(tmp_path, capsys):
    rc = main(
        [
            "compare",
            "--controllers",
            "adaptive-fuzy",
            "--seeds",
            "1",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert rc == 2
    assert "did you mean 'adaptive-fuzzy'" in capsys.readouterr().err
    assert not (tmp_path / "results.json").exists()


def test_main_without_arguments_is_the_paper_comparison():
    args = build_parser().parse_args(["compare"])
    assert args.scenario is None and args.seeds == 10 and args.controllers is None


def test_simulate_command(tmp_path, capsys):
    rc = main(
        [
            "simulate",
            "--scenario",
            "dos",
            "--policy",
            "random",
            "--seed",
            "3",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 0
    assert "trajectory.npz" in capsys.readouterr().out
    run = Rollout.load(tmp_path / "trajectory.npz")  # the one trajectory format
    assert run.state.shape == (1, 4, 2, 2001) and run.t[-1] == pytest.approx(20.0)
    assert run.policy == "random" and list(run.seeds) == [3]
    import matplotlib.image

    img = matplotlib.image.imread(tmp_path / "trajectory.png")
    assert img.ndim == 3 and img.std() > 0.01


def test_a_scenario_file_in_a_folder_is_compared(tmp_path):
    """``--scenario path/to/file.yaml``: the run and figure files take a name made of the
    path's characters (no sub-folder is created under runs/ or figures/)."""
    from tests.conftest import ROOT

    path = str(ROOT / "examples" / "scenarios" / "graph-ring-16.yaml")
    out = tmp_path / "cmp"
    assert main(["compare", "--scenario", path, "--controllers", "zero", "--seeds", "1",
                 "--out", str(out), "--no-progress"]) == 0  # fmt: skip
    results = json.loads((out / "results.json").read_text())
    assert path in results["scenarios"]
    (run,) = (out / "runs").iterdir()
    assert run.name.endswith("graph-ring-16.yaml__zero.npz") and "/" not in run.name
