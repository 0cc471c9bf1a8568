"""TorchRL / BenchMARL-trained actors as policies for ``mas-envs compare --policy DIR``.

A run directory of ``examples/benchmarl_mappo.py`` holds ``policy.pt`` — the deterministic actor
as TorchScript, ``(B, N, D)`` observations -> ``(B, N, 1)`` actions in [-1, 1] — and
``meta.json`` (format ``mas-envs/torchscript-actor-v1``: observation layout, followers,
control step, decision interval, how it was trained). Loading needs torch only (no TorchRL or
BenchMARL): ``torch.jit.load`` reads the TorchScript graph and its tensors; nothing in the
directory is unpickled as Python objects.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from controllers.callable import CallablePolicy

FORMAT = "mas-envs/torchscript-actor-v1"


def is_torchscript_run(path: Path) -> bool:
    """True if ``path`` is a directory with a TorchScript actor and its ``meta.json``."""
    meta = path / "meta.json"
    if not (path.is_dir() and (path / "policy.pt").exists() and meta.exists()):
        return False
    try:
        return json.loads(meta.read_text()).get("format") == FORMAT
    except (ValueError, OSError):
        return False


class TorchScriptPolicy(CallablePolicy):
    """A traced actor on the controllers' interface; refuses scenarios whose observation
    layout, follower count or control step differ from training."""

    def __init__(self, module: Any, meta: dict, name: str):
        import torch

        self.module, self.meta = module, meta
        self.trained_layout = {k: slice(*v) for k, v in meta["observation_layout"].items()}

        def act(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                a = self.module(torch.as_tensor(obs, dtype=torch.float32))
            return a.reshape(obs.shape[:2]).numpy().astype(float).clip(-1.0, 1.0)

        act.decision_interval = int(meta["decision_interval"])
        super().__init__(act, name=name)

    def bind(self, env: Any) -> TorchScriptPolicy:
        target = getattr(env, "unwrapped", env)
        layout = getattr(target, "observation_layout", None) or getattr(target, "layout", None)
        sc, meta = target.scenario, self.meta
        if dict(layout) != self.trained_layout or sc.n_agents != meta["n_agents"]:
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


def load_torchscript_policy(path: str | Path) -> TorchScriptPolicy:
    """The actor of a run directory (module docstring) as a policy."""
    import torch

    run = Path(path)
    meta = json.loads((run / "meta.json").read_text())
    if meta.get("format") != FORMAT:
        raise ValueError(f"{run / 'meta.json'}: format {meta.get('format')!r}, expected {FORMAT}")
    try:
        module = torch.jit.load(str(run / "policy.pt"), map_location="cpu")
    except RuntimeError as exc:
        raise ValueError(f"{run / 'policy.pt'} is not a TorchScript actor: {exc}") from exc
    module.eval()
    return TorchScriptPolicy(module, meta, name=meta.get("name") or f"torchrl:{run.name}")
