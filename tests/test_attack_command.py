"""``mas-envs attack`` end to end on a tiny budget of training: the files it writes, the
attacker run loaded safely and bound to an adversary env, resuming, and bad input in one line
with nothing written."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import mas_envs
from tests.helpers import one_line_error, run
from tests.test_run_dir import crafted_data, rewrite_zip

ARGS = ("attack", "--defender", "zero", "--budget", "paper", "--timesteps", "1024",
        "--eval-seeds", "2", "--no-progress")  # fmt: skip


@pytest.fixture(scope="module")
def attack_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("attack") / "zero-paper"
    proc = run(*ARGS, "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_it_writes_the_attack_and_the_scripted_grid(attack_dir):
    out, proc = attack_dir
    res = json.loads((out / "attack.json").read_text())
    scripted = json.loads((out / "scripted.json").read_text())
    assert res["format"] == "mas-envs-attack/1" and res["budget"]["name"] == "paper"
    assert res["eval_seeds"] == [10_000, 10_001] and res["objective"] == "peak"
    assert len(scripted) == 1 + 15  # no attack + the sensor grid of the paper budget
    assert res["strongest_scripted"]["name"] == res["scripted_ranking"][0]
    for key in ("no_attack", "strongest_scripted", "learned"):
        sse = res[key]["steady_state_error"]
        assert len(res[key]["per_seed"]["steady_state_error"]) == 2
        assert sse["q25"] <= sse["median"] <= sse["q75"]
    strongest = res["strongest_scripted"]["steady_state_error"]["median"]
    assert all(strongest >= scripted[n]["steady_state_error"]["median"] for n in scripted)
    runs = ("attacker-training", "attacker-training-base")  # the default --base both
    assert all(res["training"][r]["trained"] for r in runs)
    assert (out / "attack.png").stat().st_size > 10_000
    assert "median team SSE" in proc.stdout


def test_the_attacker_loads_binds_and_acts(attack_dir):
    from training import load_policy
    from training.attacker import AttackerPolicy

    pol = load_policy(attack_dir[0] / "attacker")
    assert isinstance(pol, AttackerPolicy)
    env = mas_envs.adversary_env(defender="zero", budget="paper")
    pol.bind(env)
    obs, _ = env.reset(seed=0)
    act = pol.act(obs)
    assert set(act) == set(env.agents) and all(a.shape == (3,) for a in act.values())
    assert all(np.all(np.abs(a) <= 1) for a in act.values())
    env.step(act)
    with pytest.raises(ValueError, match="10 control steps; this game has"):
        pol.bind(mas_envs.adversary_env(defender="zero", decision_interval=5))


def test_loading_the_attacker_runs_no_code_from_it(attack_dir, tmp_path):
    from training import load_policy

    evil = tmp_path / "evil"
    shutil.copytree(attack_dir[0] / "attacker", evil)
    marker = tmp_path / "PWNED"
    rewrite_zip(evil / "model.zip", {"data": crafted_data(evil, marker)})
    pol = load_policy(evil)
    pol.act_batch(np.zeros((1, 4, 9), np.float32))
    assert not marker.exists()


def test_the_same_command_again_skips_what_is_done(attack_dir):
    out, _ = attack_dir
    before = (out / "attacker" / "model.zip").stat().st_mtime_ns
    proc = run(*ARGS, "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    training = json.loads((out / "attack.json").read_text())["training"]
    assert not any(training[r]["trained"] for r in ("attacker-training", "attacker-training-base"))
    assert (out / "attacker" / "model.zip").stat().st_mtime_ns == before


def test_bad_input_is_one_line_and_writes_nothing(attack_dir, tmp_path):
    out, _ = attack_dir
    one_line_error(run(*ARGS[:4], "ful", *ARGS[5:], "--out", str(tmp_path / "a")),
                   r"unknown budget 'ful'; did you mean 'full'")  # fmt: skip
    one_line_error(run("attack", "--defender", "nope", "--budget", "paper", "--out",
                       str(tmp_path / "b")), r"defender 'nope' is neither a controller")  # fmt: skip
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    before = (out / "attack.json").read_bytes()
    one_line_error(run(*ARGS, "--seed", "3", "--out", str(out)), r"holds an attack with other "
                   r"arguments")  # fmt: skip
    assert (out / "attack.json").read_bytes() == before


def test_clock_base_and_keep_best_reach_the_attacker_and_its_loaded_policy(tmp_path):
    """--clock --base strongest --keep-best: the run's config names the strongest scripted
    attack as its base; the selected attacker is the stronger of the untrained and the trained
    one; it reads 9 + 12 inputs and acts as its base plus its own correction."""
    from training import load_policy
    from training.attacker import with_clock

    out = tmp_path / "clock-base"
    proc = run(*ARGS, "--base", "strongest", "--keep-best", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    res = json.loads((out / "attack.json").read_text())
    # --keep-best: the untrained attacker and the final one were the candidates; the
    # strongest on the selection seeds is OUT/attacker
    sel = json.loads((out / "attacker" / "selection.json").read_text())
    steps = res["training"]["timesteps"]
    assert sel == res["training"]["selection"]
    assert set(sel["candidates"]) == {"attacker-training:0", f"attacker-training:{steps}"}
    assert sel["candidates"][sel["selected"]] == max(sel["candidates"].values())
    assert (out / "attacker-training" / "model.zip").exists()
    pol = load_policy(out / "attacker")
    assert pol.config.attacker_clock and json.loads((out / "attacker" / "meta.json").read_text())[
        "num_timesteps"
    ] == int(sel["selected"].split(":")[1])
    assert pol.config.attacker_base == res["strongest_scripted"]["name"]
    assert pol.model.observation_space.shape == (9 + 12,)
    game = mas_envs.adversary.AdversaryCore(defender="zero", budget="paper", n_envs=2)
    obs = game.reset(seeds=[0, 1])
    for _ in range(30):
        obs = game.step(pol.act_batch(obs))["obs"]
    t = obs[:, 0, 0].astype(float)
    x = with_clock(obs.reshape(-1, 9), slice(0, 1), pol.clock)
    assert x.shape == (8, 21)
    np.testing.assert_allclose(x[0, 9 + 3], np.sin(2 * np.pi * 0.5 * t[0]), atol=1e-6)  # 0.5 Hz
    n = pol.norm
    z = np.clip((x - n["mean"]) / np.sqrt(n["var"] + n["epsilon"]), -n["clip_obs"], n["clip_obs"])
    own, _ = pol.model.predict(z.astype(np.float32), deterministic=True)
    want = np.clip(own.reshape(2, 4, 3) + pol.base(t, 4), -1, 1)
    np.testing.assert_allclose(pol.act_batch(obs), want, atol=1e-6)


def test_an_untrained_correction_is_its_base_attack_exactly(tmp_path):
    """The untrained attacker of --base strongest (the training's step-0 checkpoint) plays
    exactly the strongest scripted attack (against the zero controller), here replayed against
    adaptive-fuzzy: the same per-seed SSE, bit for bit."""
    from training import load_policy
    from training.attacker_selection import candidates, install
    from training.evaluation.attack_runs import run_attack
    from training.scripted_attacks import scripted_attacks

    out = tmp_path / "base"
    proc = run(*ARGS, "--base", "strongest", "--keep-best", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    res = json.loads((out / "attack.json").read_text())
    steps, model, stats = candidates(out / "attacker-training")[0]
    assert steps == 0
    pol = load_policy(install(out / "attacker-training", model, stats, 0, tmp_path / "step0"))
    wave = scripted_attacks(mas_envs.adversary.make_budget("paper"), 20.0)[
        res["strongest_scripted"]["name"]]  # fmt: skip
    seeds = res["eval_seeds"]
    over = {"random_init": True}
    a = run_attack(pol, "adaptive-fuzzy", "paper", "paper-fault-attack", seeds, 10, **over)
    b = run_attack(wave, "adaptive-fuzzy", "paper", "paper-fault-attack", seeds, 10, **over)
    none = run_attack(None, "adaptive-fuzzy", "paper", "paper-fault-attack", seeds, 10, **over)
    assert not a["diverged"].any()
    np.testing.assert_array_equal(a["steady_state_error"], b["steady_state_error"])
    assert np.all(a["steady_state_error"] > none["steady_state_error"])  # it does attack


def test_an_unknown_base_is_one_line(tmp_path):
    one_line_error(run(*ARGS, "--base", "square@7", "--out", str(tmp_path / "a")),
                   r"scripted attack 'square@7' is not in budget 'paper'")  # fmt: skip


def test_base_both_selects_over_two_trainings(tmp_path):
    """--base both: one attacker from scratch, one from the strongest scripted attack, each
    with its untrained and its final policy as candidates; the strongest of the four is the
    attacker, and its SSE on the evaluation seeds is what attack.json reports."""
    out = tmp_path / "both"
    proc = run(*ARGS, "--base", "both", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    res = json.loads((out / "attack.json").read_text())
    sel = res["training"]["selection"]
    assert {c.split(":")[0] for c in sel["candidates"]} == {
        "attacker-training",
        "attacker-training-base",
    }
    assert len(sel["candidates"]) == 4
    assert sel["candidates"][sel["selected"]] == max(sel["candidates"].values())
    from training import load_policy

    chosen_base = load_policy(out / "attacker").config.attacker_base
    expected = (
        res["strongest_scripted"]["name"]
        if sel["selected"].startswith("attacker-training-base")
        else None
    )
    assert chosen_base == expected
