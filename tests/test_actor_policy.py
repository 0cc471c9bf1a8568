"""training.torchrl_policy: an exported TorchRL/BenchMARL actor (weights + architecture spec)
is rebuilt and acts as an independent numpy forward pass computes; a TorchScript archive, a
pickle carrying objects and a spec that does not fit the weights are refused with one line,
and nothing in the directory runs."""

from __future__ import annotations

import json
import pickle
import warnings

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import mas_envs  # noqa: E402
from training.policy import load_policy  # noqa: E402
from training.torchrl_policy import FORMAT, TORCHSCRIPT_FORMAT, WEIGHTS  # noqa: E402

SCENARIO = "paper-fault-attack"


def _meta(arch: dict | None = None, fmt: str = FORMAT) -> dict:
    sc = mas_envs.make_scenario(SCENARIO)
    return {
        "format": fmt, "name": "mlp:test", "decision_interval": 10,
        "control_dt": sc.control_dt, "n_agents": sc.n_agents, "obs_dim": sc.obs_dim,
        "observation_layout": {k: [v.start, v.stop] for k, v in sc.observation_layout.items()},
        **({"architecture": arch} if arch is not None else {}),
    }  # fmt: skip


def _weights(layers, per_agent, n, seed=0):
    g = torch.Generator().manual_seed(seed)
    lead = (n,) if per_agent else ()
    out = {}
    for k, (i, o) in enumerate(zip(layers[:-1], layers[1:])):
        out[f"{k}.weight"] = torch.randn(*lead, o, i, generator=g) * 0.5
        out[f"{k}.bias"] = torch.randn(*lead, o, generator=g) * 0.1
    return out


def _write(run, arch, weights, fmt=FORMAT):
    run.mkdir(parents=True, exist_ok=True)
    (run / "meta.json").write_text(json.dumps(_meta(arch, fmt)))
    if weights is not None:
        torch.save(weights, run / WEIGHTS)
    return run


def _numpy_actor(obs, weights, arch):
    """The spec's forward pass in float64 numpy: tanh hidden layers, the loc half squashed."""
    x = np.asarray(obs, np.float64)
    n_layers = len(arch["layers"]) - 1
    for k in range(n_layers):
        w = weights[f"{k}.weight"].double().numpy()
        b = weights[f"{k}.bias"].double().numpy()
        x = (np.einsum("bni,noi->bno", x, w) if arch["per_agent"] else x @ w.T) + b
        if k < n_layers - 1:
            x = np.tanh(x)
    lo, hi = arch["low"], arch["high"]
    return lo + (hi - lo) * (np.tanh(x[..., 0]) + 1) / 2


@pytest.mark.parametrize("per_agent", [False, True])
def test_the_actor_is_rebuilt_from_its_spec_and_acts_as_computed(tmp_path, per_agent):
    sc = mas_envs.make_scenario(SCENARIO)
    arch = {"layers": [sc.obs_dim, 16, 16, 2], "activation": "tanh", "per_agent": per_agent,
            "loc": [0, 1], "low": -1.0, "high": 1.0}  # fmt: skip
    w = _weights(arch["layers"], per_agent, sc.n_agents)
    pol = load_policy(_write(tmp_path / "run", arch, w))
    assert pol.name == "mlp:test" and pol.decision_interval == 10
    obs = np.random.default_rng(1).normal(0, 2, (5, sc.n_agents, sc.obs_dim))
    got = pol.actor(obs)
    np.testing.assert_allclose(got, _numpy_actor(obs, w, arch), atol=1e-5)
    assert got.shape == (5, sc.n_agents) and np.abs(got).max() <= 1.0
    env = mas_envs.BatchedCore(sc, 1)
    pol.bind(env)
    three = mas_envs.BatchedCore(mas_envs.make_scenario("randomized", n_agents=3), 1)
    if per_agent:  # one network per follower: only the trained N
        with pytest.raises(ValueError, match="followers"):
            pol.bind(three)
    else:  # one shared network acts per follower on its own observation: any N
        pol.bind(three)
        obs3 = np.random.default_rng(2).normal(0, 2, (2, 3, sc.obs_dim))
        np.testing.assert_allclose(pol.act_batch(obs3), _numpy_actor(obs3, w, arch), atol=1e-5)


def _torchscript(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.jit.script(torch.nn.Linear(3, 1)).save(str(path))


def test_a_torchscript_directory_is_refused_without_loading_it(tmp_path, monkeypatch):
    def never(*a, **k):
        raise AssertionError("torch.jit.load was called")

    monkeypatch.setattr(torch.jit, "load", never)
    old = _write(tmp_path / "old", None, None, fmt=TORCHSCRIPT_FORMAT)
    _torchscript(old / "policy.pt")
    with pytest.raises(ValueError, match="TorchScript actor is refused") as e:
        load_policy(old)
    assert "\n" not in str(e.value) and "re-export" in str(e.value)
    # a TorchScript archive under the weights' name, its meta.json claiming the safe format
    sc = mas_envs.make_scenario(SCENARIO)
    arch = {"layers": [sc.obs_dim, 2], "activation": "tanh"}
    crafted = _write(tmp_path / "crafted", arch, None)
    _torchscript(crafted / WEIGHTS)
    with pytest.raises(ValueError, match="TorchScript actor is refused"):
        load_policy(crafted)


class _Payload:
    def __reduce__(self):
        import os

        return (os.system, ("touch pwned",))


def test_a_pickle_with_objects_is_refused_and_does_not_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc = mas_envs.make_scenario(SCENARIO)
    arch = {"layers": [sc.obs_dim, 2], "activation": "tanh"}
    run = _write(tmp_path / "run", arch, None)
    (run / WEIGHTS).write_bytes(pickle.dumps({"0.weight": _Payload()}))
    with pytest.raises(ValueError, match="not a weights-only tensor file") as e:
        load_policy(run)
    assert "\n" not in str(e.value)
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize(
    "arch, weights_of, match",
    [
        ({"layers": [8, 4, 2], "activation": "tanh"}, [8, 3, 2], "'0.weight' must have shape"),
        ({"layers": [8, 2], "activation": "softmax"}, [8, 2], "activation 'softmax'"),
        ({"layers": [8], "activation": "tanh"}, [8, 2], "layers must be >= 2"),
        ({"layers": [8, 2], "activation": "tanh", "low": -2}, [8, 2], "low/high"),
        ({"layers": [8, 2], "activation": "tanh", "loc": [0, 2]}, [8, 2], "loc must be"),
    ],
)  # fmt: skip
def test_a_spec_that_does_not_fit_gets_one_line(tmp_path, arch, weights_of, match):
    run = _write(tmp_path / "run", arch, _weights(weights_of, False, 4))
    with pytest.raises(ValueError, match=match) as e:
        load_policy(run)
    assert "\n" not in str(e.value)
