"""TorchRL / BenchMARL-trained actors as policies for ``mas-envs compare --policy DIR``.

A run directory of ``examples/benchmarl_mappo.py`` holds

* ``meta.json`` — format ``mas-envs/mlp-actor-v1``: the observation layout, followers, control
  step and decision interval of training, how it was trained, and ``architecture``: the
  actor's layer widths ``[D, h_1, …, out]``, its hidden activation, whether each follower has
  its own weights (``per_agent``), the slice of the output that is the action's location
  (``loc``) and the action bounds (``low``, ``high``);
* ``actor.pt`` — the weights only: a dict of tensors ``"<k>.weight"`` ``(out, in)`` and
  ``"<k>.bias"`` ``(out,)`` per layer ``k`` (a leading follower axis when ``per_agent``),
  written with ``torch.save`` and read with ``torch.load(weights_only=True)``.

The actor is rebuilt from the spec: ``a = low + (high − low)·(tanh(loc) + 1)/2``, ``loc`` the
``loc`` slice of the MLP's output — the deterministic action of a Tanh-Normal actor. Loading
reads tensors and JSON and nothing else: no Python object is unpickled and no code from the
directory runs. A TorchScript archive (``policy.pt``, format ``mas-envs/torchscript-actor-v1``)
is refused, since loading TorchScript executes the graph's code.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from controllers.callable import CallablePolicy

FORMAT = "mas-envs/mlp-actor-v1"
TORCHSCRIPT_FORMAT = "mas-envs/torchscript-actor-v1"
WEIGHTS = "actor.pt"
ACTIVATIONS = ("tanh", "relu", "elu", "gelu", "silu", "identity")


def _meta(path: Path) -> dict | None:
    try:
        meta = json.loads((path / "meta.json").read_text())
    except (ValueError, OSError):
        return None
    return meta if isinstance(meta, dict) else None


def is_actor_run(path: Path) -> bool:
    """True if ``path`` is a directory holding an exported TorchRL/BenchMARL actor (either
    format: the TorchScript one is recognised so that it can be refused by name)."""
    if not path.is_dir():
        return False
    meta = _meta(path)
    fmt = meta.get("format") if meta else None
    return fmt in (FORMAT, TORCHSCRIPT_FORMAT) or (path / "policy.pt").exists()


def _is_torchscript(file: Path) -> bool:
    """A TorchScript archive is a zip with a ``code/`` folder or ``constants.pkl``."""
    try:
        with zipfile.ZipFile(file) as z:
            return any("/code/" in n or n.endswith("constants.pkl") for n in z.namelist())
    except (zipfile.BadZipFile, OSError):
        return False


def _refuse_torchscript(run: Path) -> None:
    raise ValueError(
        f"{run}: a TorchScript actor is refused (loading TorchScript runs code from the file); "
        f"re-export it as weights and an architecture spec ({FORMAT}) with "
        "examples/benchmarl_mappo.py"
    )


def check_architecture(arch: Any, source: str) -> dict:
    """The architecture spec of ``meta.json``, validated; ``ValueError`` names the field."""
    if not isinstance(arch, dict):
        raise ValueError(f"{source}: 'architecture' must be an object, got {arch!r}")
    layers, act = arch.get("layers"), arch.get("activation")
    if not (isinstance(layers, list) and len(layers) >= 2
            and all(isinstance(w, int) and w > 0 for w in layers)):  # fmt: skip
        raise ValueError(f"{source}: architecture.layers must be >= 2 positive widths, got "
                         f"{layers!r}")  # fmt: skip
    if act not in ACTIVATIONS:
        raise ValueError(f"{source}: architecture.activation {act!r} is not one of "
                         f"{', '.join(ACTIVATIONS)}")  # fmt: skip
    loc = arch.get("loc", [0, 1])
    if not (isinstance(loc, list) and len(loc) == 2 and 0 <= loc[0] < loc[1] <= layers[-1]
            and loc[1] - loc[0] == 1):  # fmt: skip
        raise ValueError(f"{source}: architecture.loc must be [k, k+1] inside the output width "
                         f"{layers[-1]}, got {loc!r}")  # fmt: skip
    low, high = float(arch.get("low", -1.0)), float(arch.get("high", 1.0))
    if not (np.isfinite(low) and np.isfinite(high) and -1.0 <= low < high <= 1.0):
        raise ValueError(f"{source}: architecture low/high must satisfy -1 <= low < high <= 1, "
                         f"got {low}, {high}")  # fmt: skip
    return {"layers": layers, "activation": act, "per_agent": bool(arch.get("per_agent", False)),
            "loc": loc, "low": low, "high": high}  # fmt: skip


class MLPActor:
    """The deterministic actor of the spec (module docstring), ``(B, N, D) -> (B, N)``."""

    def __init__(self, arch: dict, weights: dict, n_agents: int, source: str):
        import torch

        self.arch, self.torch = arch, torch
        self.weights, self.biases = [], []
        layers = arch["layers"]
        for k, (d_in, d_out) in enumerate(zip(layers[:-1], layers[1:])):
            lead = (n_agents,) if arch["per_agent"] else ()
            for name, shape, out in ((f"{k}.weight", (*lead, d_out, d_in), self.weights),
                                     (f"{k}.bias", (*lead, d_out), self.biases)):  # fmt: skip
                t = weights.get(name)
                if not isinstance(t, torch.Tensor) or tuple(t.shape) != shape:
                    got = tuple(t.shape) if isinstance(t, torch.Tensor) else type(t).__name__
                    raise ValueError(f"{source}: tensor {name!r} must have shape {shape}, "
                                     f"got {got}")  # fmt: skip
                if not torch.isfinite(t).all():
                    raise ValueError(f"{source}: tensor {name!r} holds NaN or inf")
                out.append(t.detach().to(torch.float32))
        extra = sorted(set(weights) - {f"{k}.{p}" for k in range(len(layers) - 1)
                                       for p in ("weight", "bias")})  # fmt: skip
        if extra:
            raise ValueError(f"{source}: unexpected tensors {extra} for layers {layers}")
        self.act = {"tanh": torch.tanh, "relu": torch.relu, "elu": torch.nn.functional.elu,
                    "gelu": torch.nn.functional.gelu, "silu": torch.nn.functional.silu,
                    "identity": lambda x: x}[arch["activation"]]  # fmt: skip

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        torch = self.torch
        with torch.no_grad():
            x = torch.as_tensor(obs, dtype=torch.float32)
            last = len(self.weights) - 1
            for k, (w, b) in enumerate(zip(self.weights, self.biases)):
                if self.arch["per_agent"]:
                    x = torch.einsum("bni,noi->bno", x, w) + b
                else:
                    x = x @ w.T + b
                if k < last:
                    x = self.act(x)
            lo, hi = self.arch["loc"]
            low, high = self.arch["low"], self.arch["high"]
            a = low + (high - low) * (torch.tanh(x[..., lo:hi]) + 1.0) / 2.0
        return a.reshape(obs.shape[:2]).numpy().astype(float).clip(-1.0, 1.0)


class ActorPolicy(CallablePolicy):
    """An exported actor on the controllers' interface; refuses scenarios whose observation
    layout, follower count or control step differ from training."""

    def __init__(self, actor: MLPActor, meta: dict, name: str):
        self.actor, self.meta = actor, meta
        self.trained_layout = {k: slice(*v) for k, v in meta["observation_layout"].items()}
        act = lambda obs: actor(obs)  # noqa: E731
        act.decision_interval = int(meta["decision_interval"])
        super().__init__(act, name=name)

    def bind(self, env: Any) -> ActorPolicy:
        target = getattr(env, "unwrapped", env)
        layout = getattr(target, "observation_layout", None) or getattr(target, "layout", None)
        sc, meta = target.scenario, self.meta
        # a shared actor acts per follower: any N with the trained layout; per-agent: that N
        other_n = sc.n_agents != meta["n_agents"] and self.actor.arch["per_agent"]
        if dict(layout) != self.trained_layout or other_n:
            raise ValueError(
                f"policy {self.name!r} was trained on observations {list(self.trained_layout)} "
                f"({meta['n_agents']} followers); scenario {sc.name!r} has {list(layout)} "
                f"({sc.n_agents} followers)"
            )
        if not np.isclose(sc.control_dt, meta["control_dt"], rtol=1e-9, atol=0):
            raise ValueError(
                f"policy {self.name!r} was trained with control_dt = {meta['control_dt']} s; "
                f"scenario {sc.name!r} has control_dt = {sc.control_dt} s"
            )
        return super().bind(env)


def load_actor_policy(path: str | Path) -> ActorPolicy:
    """The actor of a run directory (module docstring) as a policy; ``ValueError`` (one line,
    naming the file) for a TorchScript archive, a pickle with objects, or a spec that does not
    match the weights."""
    import pickle

    import torch

    run = Path(path)
    meta = _meta(run)
    if meta is None:
        raise ValueError(f"{run / 'meta.json'}: missing or not a JSON object")
    fmt = meta.get("format")
    if fmt == TORCHSCRIPT_FORMAT or (fmt != FORMAT and (run / "policy.pt").exists()):
        _refuse_torchscript(run)
    if fmt != FORMAT:
        raise ValueError(f"{run / 'meta.json'}: format {fmt!r}, expected {FORMAT}")
    for key in ("observation_layout", "n_agents", "control_dt", "decision_interval"):
        if key not in meta:
            raise ValueError(f"{run / 'meta.json'}: missing {key!r}")
    arch = check_architecture(meta.get("architecture"), str(run / "meta.json"))
    file = run / WEIGHTS
    if not file.exists():
        raise FileNotFoundError(f"{file}: no such file")
    if _is_torchscript(file):
        _refuse_torchscript(run)
    try:
        weights = torch.load(file, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, AttributeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"{file}: not a weights-only tensor file ({first})") from None
    if not isinstance(weights, dict) or not all(isinstance(k, str) for k in weights):
        raise ValueError(f"{file}: expected a dict of named tensors, got {type(weights).__name__}")
    actor = MLPActor(arch, weights, int(meta["n_agents"]), str(file))
    return ActorPolicy(actor, meta, name=meta.get("name") or f"torchrl:{run.name}")
