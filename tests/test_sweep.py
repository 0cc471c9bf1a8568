"""``mas-envs sweep``: the grid, per-env cores, equality with single runs, bad input, resume, the
robustness summary and the Ray backend's missing-extra error (local = Ray: test_sweep_ray.py)."""

from __future__ import annotations

import csv
import json
import os
import signal
import sys

import numpy as np
import pytest

import mas_envs
from mas_envs import BatchedCore
from tests.conftest import EXAMPLE_RUN, GAIN, SENSOR
from tests.helpers import spawn, tree, wait_for
from training.cli.main import main
from training.evaluation.chunks import Thresholds
from training.evaluation.compare import METRICS, compare
from training.evaluation.grid import Axis, Grid, SweepError
from training.evaluation.metrics import COLUMNS
from training.evaluation.rollout import rollout
from training.evaluation.sweep import sweep
from training.evaluation.sweep_report import summary

#: a small grid whose cells span success and failure for the analytic laws
SMALL = dict(scenario="paper-fault-attack", axes=[f"{GAIN}=0:0.6:3", f"{SENSOR}=0,0.4"],
             controllers=["adaptive-fuzzy", "pd"], seeds=2, random_init=True)  # fmt: skip


def read_rows(path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "small"
    data = sweep(**SMALL, out_dir=out, progress=False, log=lambda s: None)
    return out, data


# ------------------------------------------------------------------------------ the grid
def test_axis_ranges_and_lists():
    a = Axis.parse("faults.gain[0].value=0.05:1:20")
    assert len(a) == 20 and a.values[0] == 0.05 and a.values[-1] == 1.0
    np.testing.assert_allclose(np.diff(a.values), 0.05, rtol=1e-12)
    assert Axis.parse("attacks.dos.duty_cycle=0.1,0.5,0.3").values == (0.1, 0.5, 0.3)
    assert Axis.parse("x=2:2:1").values == (2.0,)


def test_mild_end_is_the_no_effect_value():
    rho = Axis.parse("faults.gain[0].value=0.05:1:4")
    assert rho.neutral == 1.0 and rho.values[rho.severity_order()[0]] == 1.0
    amp = Axis.parse(f"{SENSOR}=0:0.5:3")
    assert amp.neutral == 0.0 and amp.values[amp.severity_order()[-1]] == 0.5
    assert Axis.parse("attacks.channel[0].gain=-1:1:5").neutral == 1.0


@pytest.mark.parametrize(
    "text, message",
    [
        ("faults.gain[0].value=0:1:0", "N = 0 is not allowed"),
        ("faults.gain[0].value=0:1:-2", "N = -2 is not allowed"),
        ("faults.gain[0].value=1:0.05:5", "LO = 1 > HI = 0.05"),
        ("faults.gain[0].value=a:1:5", "LO 'a' is not a number"),
        ("faults.gain[0].value=0:1:2.5", "N = '2.5' is not an integer"),
        ("faults.gain[0].value", "not of the form PATH=LO:HI:N"),
        ("faults.gain[0].value=0:1", "three parts"),
        ("faults.gain[0].value=0.1,0.1", "repeated"),
    ],
)
def test_bad_axes_are_named(text, message):
    with pytest.raises(SweepError, match=message.replace("[", r"\[").replace("(", r"\(")):
        Axis.parse(text)


@pytest.mark.parametrize(
    "axis, message",
    [
        ("faults.gain[0].kind=0:1:2", "not a number"),
        ("random_init=0:1:2", "not a number"),
        ("attacks.sensor[0].states=0:1:2", "not a number"),
        ("faults.gain[3].amplitude=0:1:2", "has 1 element"),
        ("faults.gain[0].amplitud=0:1:2", "did you mean 'amplitude'"),
        ("attacks.dos.duty_cycle=0.1:0.5:2", "dos"),  # paper-fault-attack has no DoS
        ("faults.gain[0].amplitude=0:5:2", "amplitude"),  # rho = 1 ± 5 crosses zero: invalid cell
    ],
)
def test_axes_must_name_numeric_fields_of_the_scenario(axis, message):
    with pytest.raises(SweepError, match=message.replace("[", r"\[")):
        Grid("paper-fault-attack", [Axis.parse(axis)])


def test_cells_are_the_overridden_scenarios():
    g = Grid("paper-fault-attack", [Axis.parse(f"{GAIN}=0:0.6:3"), Axis.parse(f"{SENSOR}=0,0.4")])
    assert g.shape == (3, 2) and g.n_cells == 6
    assert g.overrides(3) == {GAIN: 0.3, SENSOR: 0.4}  # row-major: the last axis fastest
    sc = g.scenario(3)
    assert sc.faults.gain[0].amplitude == 0.3 and sc.attacks.sensor[0].amplitude == 0.4
    assert sc == mas_envs.make_scenario("paper-fault-attack", **{GAIN: 0.3, SENSOR: 0.4})


# ------------------------------------------------------------------------------ per-env cores
def _mixed_scenarios():
    """Twelve envs (the block kernel: E >= 8) differing in DoS timing, faults, attacks and
    initial state, including randomised components."""
    out = []
    for d in (0.1, 0.4, 0.7):
        for amp in (0.0, 0.5):
            out.append(mas_envs.make_scenario("dos", **{"attacks.dos.duty_cycle": d, GAIN: amp}))
    rnd = mas_envs.make_scenario("dos", random_init=True)
    out += [rnd, rnd, mas_envs.make_scenario("dos", **{"faults.bias[0].amplitude": 0.9})]
    out += [mas_envs.make_scenario("dos", **{"attacks.dos.mean_duration": 1.5})] * 3
    return out


def test_a_core_of_different_scenarios_runs_each_env_as_its_own_core():
    scs = _mixed_scenarios()
    seeds = list(range(100, 100 + len(scs)))
    core = BatchedCore.from_scenarios(scs)
    singles = [BatchedCore(s, 1) for s in scs]
    obs = core.reset(seeds=seeds)
    for e, (c, s) in enumerate(zip(singles, seeds)):
        np.testing.assert_array_equal(obs[e], c.reset(seeds=[s])[0])
    rng = np.random.default_rng(0)
    for _ in range(150):
        u = rng.uniform(-20, 20, (len(scs), 4))
        res = core.step(u)
        for e, c in enumerate(singles):
            r = c.step(u[e : e + 1])
            np.testing.assert_array_equal(res.obs[e], r.obs[0])
            np.testing.assert_array_equal(res.state[e], r.state[0])
            np.testing.assert_array_equal(res.reward[e], r.reward[0])


def test_a_core_refuses_envs_that_differ_in_shared_parts():
    base = mas_envs.make_scenario("paper-fault-attack")
    for other, field in [
        (mas_envs.make_scenario("paper-fault-attack", u_max=10.0), "u_max"),
        (mas_envs.make_scenario("dos"), "graph"),
        (mas_envs.make_scenario("paper-fault-attack", control_dt=0.02), "control_dt"),
    ]:
        with pytest.raises(ValueError, match=field):
            BatchedCore.from_scenarios([base, other])


# ------------------------------------------------------------------------------ equal to single runs
def assert_rows_equal_single_rollouts(rows: list[dict]) -> None:
    for r in rows:
        sc = mas_envs.make_scenario(
            "paper-fault-attack",
            random_init=True,
            **{GAIN: float(r[GAIN]), SENSOR: float(r[SENSOR])},
        )
        m = rollout(r["method"], sc, [int(r["seed"])]).metrics()
        for col, key in METRICS.items():
            assert float(r[col]) == float(np.asarray(m[key])[0]), (r["method"], col)


def test_sweep_episodes_equal_single_rollouts_of_their_cell_and_seed(small_sweep):
    """One episode per method and sensor-attack level (the slow test checks all 24)."""
    out, _ = small_sweep
    rows = read_rows(out / "sweep.csv")
    assert len(rows) == 2 * 6 * 2  # methods × cells × seeds
    assert_rows_equal_single_rollouts(rows[::7])


@pytest.mark.slow
def test_every_sweep_episode_equals_a_single_rollout_of_its_cell_and_seed(small_sweep):
    out, _ = small_sweep
    assert_rows_equal_single_rollouts(read_rows(out / "sweep.csv"))


@pytest.mark.slow
def test_a_sweep_cell_equals_a_compare_run_of_that_cell(small_sweep, tmp_path):
    out, _ = small_sweep
    res = compare(["paper-fault-attack"], ["adaptive-fuzzy"], seeds=2, out_dir=tmp_path / "c",
                  figures=False, progress=False, log=lambda s: None,
                  overrides={GAIN: 0.6, SENSOR: 0.4, "random_init": True})  # fmt: skip
    got = res["scenarios"]["paper-fault-attack"]["controllers"]["adaptive-fuzzy"]
    rows = [r for r in read_rows(out / "sweep.csv")
            if r["method"] == "adaptive-fuzzy" and float(r[GAIN]) == 0.6 and float(r[SENSOR]) == 0.4]  # fmt: skip
    assert [int(r["seed"]) for r in rows] == [0, 1]
    for col in ("settling_time", "steady_state_error", "control_effort", "iae", "diverged"):
        assert [float(r[col]) for r in rows] == [float(v) for v in got[col]["per_seed"]], col


@pytest.mark.slow
def test_a_dos_duty_cycle_axis_shares_one_core_and_matches_single_runs(tmp_path):
    data = sweep("dos", ["attacks.dos.duty_cycle=0.1,0.6", "attacks.dos.mean_duration=0.2,1.0"],
                 controllers=["adaptive-fuzzy"], seeds=2, out_dir=tmp_path / "d",
                 figures=False, progress=False, log=lambda s: None)  # fmt: skip
    chunks = sorted(p.name for p in (tmp_path / "d" / "chunks").glob("*.npy"))
    assert chunks == ["00-adaptive-fuzzy__g000__0000000.npy"]  # 4 cells × 2 seeds, one core
    paths = [a["path"] for a in data["grid"]["axes"]]
    for r in read_rows(tmp_path / "d" / "sweep.csv"):
        sc = mas_envs.make_scenario("dos", **{k: float(r[k]) for k in paths})
        m = rollout("adaptive-fuzzy", sc, [int(r["seed"])]).metrics()
        assert float(r["steady_state_error"]) == float(m["team_steady_state_error"][0])
        assert float(r["settling_time"]) == float(m["team_settling_time"][0])


def test_success_follows_the_thresholds(small_sweep):
    out, data = small_sweep
    thr = Thresholds()
    for r in read_rows(out / "sweep.csv"):
        ok = (
            r["diverged"] == "0"
            and float(r["settling_time"]) <= thr.st_max
            and float(r["steady_state_error"]) <= thr.sse_max
        )
        assert r["success"] == ("1" if ok else "0")
    agg = data["aggregates"]["pd"]["success_rate"]
    assert np.shape(agg) == (3, 2)


# ------------------------------------------------------------------------------ outputs
def test_outputs_are_written(small_sweep):
    out, data = small_sweep
    names = {p.name for p in out.iterdir()}
    assert {"sweep.csv", "sweep.json", "summary.md", "figures", "chunks"} <= names
    figs = sorted(p.name for p in (out / "figures").iterdir())
    assert figs == ["diff_adaptive-fuzzy__pd.png", "map_adaptive-fuzzy.png", "map_pd.png"]
    on_disk = json.loads((out / "sweep.json").read_text())
    assert on_disk["grid"]["shape"] == [3, 2] and on_disk["columns"] == list(COLUMNS)
    assert set(on_disk["summary"]) == {"adaptive-fuzzy", "pd"}
    md = (out / "summary.md").read_text()
    assert "| adaptive-fuzzy |" in md and f"margin along `{GAIN}`" in md


def test_summary_area_worst_cell_and_margins_on_a_known_map():
    """A 3 × 4 map with a known success region: rows = rho base 0.4 to 1 (mild end 1, the
    last row), columns = an amplitude 0..0.3 (mild end 0)."""
    g = Grid("paper-fault-attack", [Axis.parse("faults.gain[0].base=0.4,0.7,1.0"),
                                    Axis.parse(f"{SENSOR}=0:0.3:4")])  # fmt: skip
    ok = np.array([[0, 0, 0, 0],  # base 0.4: fails everywhere
                   [1, 1, 0, 0],  # base 0.7
                   [1, 1, 1, 0]])  # rho = 1.0 (mild)  # fmt: skip
    res = np.zeros((g.n_cells, 10, len(COLUMNS)))
    res[..., COLUMNS.index("success")] = ok.reshape(-1, 1)
    res[..., COLUMNS.index("steady_state_error")] = np.arange(g.n_cells)[:, None]
    res[1, :, COLUMNS.index("success")] = [1] * 8 + [0] * 2  # 80 % < 90 %: outside the region
    s = summary(res, g, Thresholds())
    assert s["success_region_pct"] == pytest.approx(100 * 5 / 12)
    assert s["margin"] == {"faults.gain[0].base": 0.7, SENSOR: pytest.approx(0.2)}
    # success 0 in six cells; the tie goes to the largest median SSE: the last cell (SSE = 11)
    assert s["worst_cell"]["faults.gain[0].base"] == 1.0 and s["worst_cell"][SENSOR] == 0.3
    assert s["worst_cell"]["median_steady_state_error"] == 11.0


# ------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "argv, message",
    [
        (["--axis", f"{GAIN}=0:1:0"], "N = 0"),
        (["--axis", f"{GAIN}=0.6:0:3"], "LO = 0.6 > HI = 0"),
        (["--axis", "faults.gain[0].kind=0:1:3"], "not a number"),
        (["--axis", f"{GAIN}=0:0.6:3", "--controllers", "adaptive-fuzy"], "adaptive-fuzzy"),
        (
            ["--axis", f"{GAIN}=0:0.6:3", "--policy", "no/such/run"],
            "policy no/such/run does not exist",
        ),
        (["--axis", f"{GAIN}=0:0.6:3", "--seeds", "0"], "seeds = 0"),
        (["--axis", f"{GAIN}=0:0.6:3", "--scenario", "nope"], "nope"),
        (["--axis", f"{GAIN}=0:0.6:3", "--diff", "pd,zero"], "--diff 'zero'"),
        (["--axis", f"{GAIN}=0:0.6:3", "--address", "1.2.3.4:6379"], "--backend ray"),
        ([], "at least one --axis"),
    ],
)
def test_bad_sweeps_fail_before_writing_anything(tmp_path, capsys, argv, message):
    out = tmp_path / "s"
    code = main(["sweep", "--controllers", "pd", "--seeds", "1", *argv, "--out", str(out),
                 "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and message in err, err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_an_out_dir_holding_a_different_sweep_is_refused_and_unchanged(small_sweep, capsys):
    out, _ = small_sweep
    before = tree(out)
    code = main(["sweep", "--axis", f"{GAIN}=0:0.6:4", "--axis", f"{SENSOR}=0,0.4",
                 "--controllers", "adaptive-fuzzy,pd", "--seeds", "2", "--random-init",
                 "--out", str(out), "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "holds a different sweep" in err and "axes" in err, err
    assert tree(out) == before


def test_an_out_dir_holding_other_files_is_refused(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    code = main(["sweep", "--axis", f"{GAIN}=0:0.6:2", "--controllers", "pd", "--seeds", "1",
                 "--out", str(tmp_path), "--no-progress"])  # fmt: skip
    assert code == 2 and "is not an output of mas-envs sweep" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_the_same_sweep_again_rewrites_identical_files(small_sweep):
    out, _ = small_sweep
    before = tree(out)
    sweep(**SMALL, out_dir=out, progress=False, log=lambda s: None)
    assert tree(out) == before


def test_worker_processes_write_the_files_of_one_process(small_sweep, tmp_path):
    """Chunks in 2 worker processes (numba on one thread each) give the in-process sweep's
    sweep.csv and summary byte for byte, and every chunk's rows bit for bit."""
    out, _ = small_sweep
    env = {k: os.environ.get(k) for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS")}
    for name, kw in (("one", dict(workers=1)), ("two", dict(workers=2))):
        sweep(**SMALL, out_dir=tmp_path / name, chunk_size=5, progress=False,
              figures=False, log=lambda s: None, **kw)  # fmt: skip
    one, two = tmp_path / "one", tmp_path / "two"
    assert len(list((two / "chunks").glob("*.npy"))) == 6  # 12 episodes of 2 methods, by 5
    for f in ("sweep.csv", "summary.md"):
        assert (two / f).read_bytes() == (one / f).read_bytes() == (out / f).read_bytes()
    for npy in (one / "chunks").glob("*.npy"):
        assert np.array_equal(np.load(npy), np.load(two / "chunks" / npy.name), equal_nan=True)
    assert {k: os.environ.get(k) for k in env} == env  # restored once the workers started


@pytest.mark.parametrize(
    "kw, message",
    [(dict(workers=0), "workers = 0"), (dict(workers=2, backend="ray"), "--backend local")],
)
def test_bad_workers_are_refused_before_writing(tmp_path, kw, message):
    with pytest.raises(SweepError, match=message):
        sweep(**SMALL, out_dir=tmp_path / "w", progress=False, **kw)
    assert not (tmp_path / "w").exists()


def test_small_sweeps_stay_in_process_and_large_ones_use_a_worker_per_cpu(monkeypatch):
    from training.evaluation import workers
    from training.evaluation.chunks import Chunk

    def chunks(n, size):
        return [Chunk(0, 0, i, tuple(range(size)), (0,) * size) for i in range(n)]

    monkeypatch.setattr(workers.os, "cpu_count", lambda: 2)
    assert workers.default_workers(chunks(1, 4096)) == 1  # one chunk: nothing to share
    assert workers.default_workers(chunks(4, 100)) == 1  # too little work for the start-up
    assert workers.default_workers(chunks(4, 1024)) == 2
    monkeypatch.setattr(workers.os, "cpu_count", lambda: 8)
    assert workers.default_workers(chunks(3, 1024)) == 3  # never more than the chunks


def test_ray_backend_without_ray_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(SweepError, match=r'extra "ray".*pip install -e ".\[ray\]"'):
        sweep("paper-fault-attack", [f"{GAIN}=0:0.6:2"], ["pd"], seeds=1, backend="ray",
              out_dir=tmp_path / "r", progress=False)  # fmt: skip
    assert not (tmp_path / "r").exists()


# ------------------------------------------------------------------------------ resume
RESUME_ARGS = ["sweep", "--axis", f"{GAIN}=0:0.6:4", "--axis", f"{SENSOR}=0,0.4",
               "--controllers", "pd,conventional", "--seeds", "2", "--random-init",
               "--chunk-size", "4", "--no-progress"]  # fmt: skip


@pytest.mark.parametrize("workers", [[], ["--workers", "2"]], ids=["in-process", "2-workers"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.slow
def test_an_interrupted_sweep_resumes_to_exactly_the_uninterrupted_files(tmp_path, sig, workers):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert main([*RESUME_ARGS, "--out", str(whole)]) == 0
    proc = spawn(*RESUME_ARGS, *workers, "--out", str(cut))
    chunks = cut / "chunks"
    wait_for(lambda: len(list(chunks.glob("*.npy"))) >= 2, proc=proc)
    proc.send_signal(sig)
    said = "".join(proc.communicate(timeout=120))
    assert proc.returncode == 130, said
    n_done = len(list(chunks.glob("*.npy")))
    assert 2 <= n_done < 8 and "run the same command again" in said, said
    assert not (cut / "sweep.csv").exists()
    assert main([*RESUME_ARGS, "--out", str(cut)]) == 0
    assert tree(cut) == tree(whole)


@pytest.mark.slow
def test_one_axis_draws_lines_and_three_axes_write_data_only(tmp_path):
    one = sweep("paper-fault-attack", [f"{GAIN}=0:0.6:3"], ["pd"], seeds=1,
                out_dir=tmp_path / "one", progress=False, log=lambda s: None)  # fmt: skip
    assert one["figures"] == ["figures/sweep_line.png"]
    three = sweep("paper-fault-attack", [f"{GAIN}=0,0.3", f"{SENSOR}=0,0.3",
                                         "faults.bias[0].amplitude=0.1,0.5"], ["pd"], seeds=1,
                  out_dir=tmp_path / "three", progress=False, log=lambda s: None)  # fmt: skip
    assert three["figures"] == [] and three["grid"]["shape"] == [2, 2, 2]
    assert np.shape(three["aggregates"]["pd"]["success_rate"]) == (2, 2, 2)
    assert set(three["summary"]["pd"]["margin"]) == {GAIN, SENSOR, "faults.bias[0].amplitude"}
    assert len(read_rows(tmp_path / "three" / "sweep.csv")) == 8


@pytest.mark.slow
def test_a_learned_run_sweeps_like_its_compare_run(tmp_path):

    from training import load_policy
    from training.cli.policies import policy_method

    run = EXAMPLE_RUN
    sweep("paper-fault-attack", [f"{SENSOR}=0,0.3"], [], policies=[policy_method(run)], seeds=2,
          random_init=True, out_dir=tmp_path / "p", figures=False, progress=False,
          log=lambda s: None)  # fmt: skip
    rows = read_rows(tmp_path / "p" / "sweep.csv")
    assert {r["method"] for r in rows} == {"ppo-randomized-s0"} and len(rows) == 4
    for r in rows:
        sc = mas_envs.make_scenario("paper-fault-attack", random_init=True,
                                    **{SENSOR: float(r[SENSOR])})  # fmt: skip
        m = rollout(load_policy(run), sc, [int(r["seed"])]).metrics()
        assert float(r["steady_state_error"]) == float(m["team_steady_state_error"][0])
        assert float(r["control_effort"]) == float(m["team_control_effort"][0])


def test_a_chunk_gives_the_same_metrics_whatever_its_metric_slab(monkeypatch):
    """run_chunk computes its episodes' metrics METRIC_SLAB at a time: slabs that cut the
    chunk anywhere give the rows of one slab, bit for bit."""
    from training.evaluation import chunks
    from training.evaluation.grid import Axis, Grid
    from training.evaluation.methods import resolve

    grid = Grid(mas_envs.make_scenario("paper-fault-attack", duration=10.0),
                [Axis.parse("faults.gain[0].amplitude=0:0.5:4")])  # fmt: skip
    (chunk,) = chunks.plan(grid, 1, [0, 1], 8)
    method, thr = resolve(["adaptive-fuzzy"], [])[0], chunks.Thresholds()
    rows = {}
    for slab in (3, 8):
        monkeypatch.setattr(chunks, "METRIC_SLAB", slab)
        rows[slab] = chunks.run_chunk(grid, chunk, method, thr)
    assert rows[3].shape == (8, len(chunks.COLUMNS)) and np.isfinite(rows[3][:, 0]).all()
    np.testing.assert_array_equal(rows[3], rows[8])
