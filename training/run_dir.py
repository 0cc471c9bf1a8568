"""The run directory ``mas-envs train`` writes, and how it is read back — without pickle.

A run directory holds

* ``config.yaml`` — the exact :class:`~training.config.TrainConfig`;
* ``model.zip`` — the SB3 archive (``model.save``);
* ``normalize.npz`` — every VecNormalize statistic as plain arrays (observation and return
  running mean / variance / count, ``epsilon``, ``clip_obs``, ``clip_reward``, ``gamma``, the
  two on/off flags);
* ``meta.json`` — observation layout, control step, decision interval, step count, why it
  stopped, package versions;
* ``checkpoints/`` — ``<algo>_<N>_steps.zip`` + ``<algo>_normalize_<N>_steps.npz`` and the
  marker ``ckpt_<N>.json`` that makes a checkpoint complete.

**Loading never unpickles.** SB3's ``Algo.load`` ``cloudpickle.loads`` every ``":serialized:"``
entry of the archive's ``data`` (policy class, spaces, schedules, …), so a crafted
``model.zip`` would run code. :func:`load_model` instead builds a fresh model from the run's
own ``config.yaml`` (the same constructor training used), reads the archive's ``*.pth``
state dicts with ``torch.load(weights_only=True)`` and takes only plain JSON numbers (the
step and update counters) from ``data``. Normalisation statistics are ``.npz`` read with
``allow_pickle=False``. Runs of the previous format (``mas-envs-run/2``, which also wrote
``vecnormalize.pkl``) load the same way for evaluation; resuming one is refused with a
message, since its return statistics exist only in the pickle.
"""

from __future__ import annotations

import contextlib
import json
import os
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs.files import atomic_write, write_json
from mas_envs.presets import make_scenario
from training.adversary_config import run_layout
from training.config import TrainConfig
from training.model import build_model

#: the format written by :func:`save_run`
RUN_FORMAT = "mas-envs-run/3"
#: formats :func:`load_model` evaluates (resuming needs :data:`RUN_FORMAT`)
READABLE_FORMATS = ("mas-envs-run/2", RUN_FORMAT)
#: the plain-number entries of an SB3 archive's ``data`` restored on load (the rest is rebuilt)
COUNTERS = ("num_timesteps", "_n_updates", "_episode_num")

_NORM_KEYS = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count", "epsilon",
              "clip_obs", "clip_reward", "gamma", "norm_obs", "norm_reward")  # fmt: skip


class RunError(ValueError):
    """A run directory (or one of its files) that cannot be used, with the file and why."""


# ---------------------------------------------------------------------------------- statistics
def save_normalization(path: Path, venv: Any) -> Path:
    """Every statistic of the VecNormalize ``venv`` in ``path`` (``.npz``, written atomically).

    Without observation normalisation SB3 keeps no observation statistics: the file then holds
    empty ones (and ``norm_obs`` False), so it still has every key."""
    o, r = _obs_rms(venv), venv.ret_rms
    arrays = dict(obs_mean=o.mean, obs_var=o.var, obs_count=np.array(o.count), ret_mean=np.array(r.mean),
                  ret_var=np.array(r.var), ret_count=np.array(r.count), epsilon=np.array(venv.epsilon),
                  clip_obs=np.array(venv.clip_obs), clip_reward=np.array(venv.clip_reward),
                  gamma=np.array(venv.gamma), norm_obs=np.array(bool(venv.norm_obs)),
                  norm_reward=np.array(bool(venv.norm_reward)))  # fmt: skip
    return atomic_write(path, lambda p: np.savez(p, **arrays))


def _obs_rms(venv: Any) -> Any:
    """The observation statistics of a VecNormalize, or empty ones when it keeps none."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    return venv.obs_rms if venv.norm_obs else RunningMeanStd(shape=(0,))


def read_normalization(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a ``normalize.npz`` (no pickle); :class:`RunError` if damaged."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: np.asarray(z[k]) for k in z.files}
    except Exception as exc:  # numpy raises several types for a damaged archive
        raise RunError(f"{path} is corrupt or not a normalisation file ({exc})") from exc


def observation_normalizer(path: Path) -> dict[str, np.ndarray] | None:
    """``{mean, var, epsilon, clip_obs}`` for evaluation, or None (no observation scaling)."""
    if not path.exists():
        return None
    z = read_normalization(path)
    if "norm_obs" in z and not bool(z["norm_obs"]):
        return None
    mean, var = (z.get("obs_mean", z.get("mean")), z.get("obs_var", z.get("var")))
    missing = [k for k, v in (("mean", mean), ("var", var)) if v is None]
    missing += [k for k in ("epsilon", "clip_obs") if k not in z]
    if missing:
        raise RunError(f"{path} lacks {', '.join(missing)}: not a mas-envs normalisation file")
    return {"mean": mean, "var": var, "epsilon": z["epsilon"], "clip_obs": z["clip_obs"]}


def restore_normalization(venv: Any, path: Path) -> Any:
    """Set every statistic of the VecNormalize ``venv`` from ``path`` (for ``--resume``)."""
    z = read_normalization(path)
    missing = [k for k in _NORM_KEYS if k not in z]
    if missing:
        raise RunError(
            f"cannot resume from {path}: it lacks {', '.join(missing)} (a run written by an "
            "earlier mas-envs, whose statistics are only in a pickle that is never loaded); "
            "evaluate it with `mas-envs compare --policy`, or train a new run"
        )
    if bool(z["norm_obs"]) != bool(venv.norm_obs):
        raise RunError(
            f"{path}: observation normalisation {'on' if z['norm_obs'] else 'off'} in the file, "
            f"{'on' if venv.norm_obs else 'off'} in the config; the files come from different runs"
        )
    if venv.norm_obs:
        if venv.obs_rms.mean.shape != z["obs_mean"].shape:
            raise RunError(
                f"{path}: observation statistics of shape {z['obs_mean'].shape} do not fit the "
                f"env's observations {venv.obs_rms.mean.shape}; the files come from different runs"
            )
        venv.obs_rms.mean, venv.obs_rms.var = z["obs_mean"].copy(), z["obs_var"].copy()
        venv.obs_rms.count = float(z["obs_count"])
    venv.ret_rms.mean, venv.ret_rms.var = z["ret_mean"].copy(), z["ret_var"].copy()
    venv.ret_rms.count = float(z["ret_count"])
    return venv


# ---------------------------------------------------------------------------------- meta
def read_meta(run: Path, formats: tuple[str, ...] = READABLE_FORMATS) -> dict[str, Any]:
    """``run/meta.json`` checked for its format; :class:`RunError` naming the file otherwise."""
    path = run / "meta.json"
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunError(f"{path} is corrupt: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") not in formats:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise RunError(
            f"{path}: run format {got!r} is not one of {', '.join(formats)} — the run was "
            "written by another version of mas-envs; retrain it with this one"
        )
    return meta


# ---------------------------------------------------------------------------------- model
def spaces_env(cfg: TrainConfig, obs_dim: int, n_agents: int) -> Any:
    """A Gymnasium env that has only the observation and action spaces training saw (shared
    mode: one follower's ``Box(-inf, inf, (k·D,))`` and ``Box(-s, s, (1,))``, ``s`` =
    ``action_limit``; central mode all
    ``N`` followers'; ``k`` = ``frame_stack``) — enough to build the model, no simulator."""
    import gymnasium
    from gymnasium import spaces

    width = cfg.obs_size(obs_dim, n_agents) // cfg.frame_stack
    act = 3 if cfg.attacker else 1 if cfg.mode == "shared" else n_agents  # an attacker: Γ, Ω, jam

    class _Spaces(gymnasium.Env):
        observation_space = spaces.Box(-np.inf, np.inf, (cfg.frame_stack * width,), np.float32)
        action_space = spaces.Box(-cfg.action_limit, cfg.action_limit, (act,), np.float32)

    return _Spaces()


def check_archive(model_file: Path) -> None:
    """A clear error unless ``model_file`` is a complete SB3 archive (``data`` + ``policy.pth``)."""
    if not zipfile.is_zipfile(model_file):
        raise RunError(
            f"{model_file} is not a Stable-Baselines3 model: not a zip archive (a truncated or "
            "corrupt download, or another kind of file)"
        )
    try:
        with zipfile.ZipFile(model_file) as z:
            names = set(z.namelist())
            bad = z.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise RunError(f"{model_file} is a damaged zip archive ({exc})") from exc
    if bad is not None:
        raise RunError(f"{model_file} is a damaged zip archive (entry {bad!r} fails its CRC)")
    missing = [n for n in ("data", "policy.pth") if n not in names]
    if missing:
        raise RunError(
            f"{model_file} is a zip archive but not a Stable-Baselines3 model (no "
            f"{' / '.join(missing)} entry)"
        )


def _counters(model_file: Path) -> dict[str, Any]:
    """The plain JSON numbers of :data:`COUNTERS` from the archive's ``data`` (never unpickled)."""
    with zipfile.ZipFile(model_file) as z:
        try:
            data = json.loads(z.read("data").decode())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise RunError(f"{model_file}: its data entry is not JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise RunError(f"{model_file}: its data entry is not a JSON object")
    out = {}
    for key in COUNTERS:
        value = data.get(key)
        if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
            out[key] = value
    return out


def load_model(model_file: Path, cfg: TrainConfig, venv: Any, device: str = "cpu",
               tb_dir: Path | None = None) -> Any:  # fmt: skip
    """A model built by :func:`training.model.build_model` from ``cfg`` on ``venv`` (the
    training env, or :func:`spaces_env` to evaluate),
    with the weights (and optimiser states, SAC's entropy coefficient) of ``model_file`` —
    read with ``torch.load(weights_only=True)``; nothing in the archive is unpickled."""
    from stable_baselines3.common.save_util import load_from_zip_file
    from stable_baselines3.common.utils import get_device

    check_archive(model_file)
    try:
        _, params, variables = load_from_zip_file(model_file, device=get_device(device),
                                                  load_data=False)  # fmt: skip
    except Exception as exc:  # weights_only refuses anything but tensors and plain containers
        raise RunError(
            f"{model_file}: its weights could not be read safely (weights_only): {exc}"
        ) from exc
    import warnings

    with warnings.catch_warnings():  # SB3's batch-size advice concerns training, not loading
        warnings.simplefilter("ignore", UserWarning)
        model = build_model(cfg.updated(device=device), venv, tb_dir)
    try:
        model.set_parameters(params, exact_match=True, device=device)
    except Exception as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RunError(
            f"{model_file} does not fit a {cfg.algo.upper()} model with observation shape "
            f"{venv.observation_space.shape} and net_arch {list(cfg.net_arch)} (its config.yaml "
            f"and meta.json): the files come from different runs ({first})"
        ) from exc
    for name, value in (variables or {}).items():
        target = getattr(model, name, None)
        if value is None or target is None or not hasattr(target, "data"):
            continue
        target.data = value.data
    for key, value in _counters(model_file).items():
        setattr(model, key, value)
    return model


# ---------------------------------------------------------------------------------- loading
@dataclass(frozen=True)
class LoadedRun:
    """A run directory read back and checked: the model with its weights, the config, the
    observation statistics (or None), the observation layout and the training scenario."""

    path: Path
    model: Any
    config: TrainConfig
    norm: dict[str, np.ndarray] | None
    layout: dict[str, slice]
    scenario: Any
    meta: dict[str, Any]


def load_run(path: str | Path, device: str = "cpu") -> LoadedRun:
    """Read the run directory ``path`` (or the one of its ``model.zip``) without unpickling.

    Raises ``FileNotFoundError`` for a missing run or file, :class:`RunError` (a
    ``ValueError``) for a corrupt or mismatched file, naming the file and what is wrong.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"policy {path} does not exist")
    run = path if path.is_dir() else path.parent
    model_file = run / "model.zip" if path.is_dir() else path
    if path.is_dir() and not model_file.exists():
        raise FileNotFoundError(
            f"{run} holds no model.zip: not a mas-envs training run (or one that never saved; "
            "an interrupted or killed run can be continued with `mas-envs train --resume`)"
        )
    check_archive(model_file)
    for f in (run / "config.yaml", run / "meta.json"):
        if not f.exists():
            raise FileNotFoundError(
                f"{model_file} is an SB3 model, but {f.name} is missing beside it: mas-envs needs "
                f"the whole run directory that `mas-envs train` wrote ({run})"
            )
    try:
        config = TrainConfig.from_run(run / "config.yaml")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{run / 'config.yaml'}: {exc}") from exc
    meta = read_meta(run)
    if meta.get("decision_interval") != config.decision_interval:
        raise ValueError(
            f"{run}: meta.json says decision_interval {meta.get('decision_interval')!r} but "
            f"config.yaml says {config.decision_interval}; the files come from different runs"
        )
    layout = {k: slice(*v) for k, v in meta["observation_layout"].items()}
    # the spaces the model was trained on, rebuilt from the run's own config (never unpickled)
    spaces = spaces_env(config, meta["obs_dim"], meta["n_agents"])
    model = load_model(model_file, config, spaces, device=device)
    expected = config.obs_size(meta["obs_dim"], meta["n_agents"])
    if model.observation_space.shape != (expected,):
        raise ValueError(
            f"{model_file}: model observation shape {model.observation_space.shape} does not match "
            f"the run's config ({expected},); the files come from different runs"
        )
    norm = observation_normalizer(run / "normalize.npz")
    train_scenario = make_scenario(config.scenario)
    if not np.isclose(train_scenario.control_dt, meta.get("control_dt", np.nan), rtol=1e-9):
        raise ValueError(
            f"{run / 'meta.json'}: control_dt {meta.get('control_dt')!r} differs from its training "
            f"scenario's ({train_scenario.control_dt}); the files come from different runs"
        )
    return LoadedRun(run, model, config, norm, layout, train_scenario, meta)


# ---------------------------------------------------------------------------------- lock
@contextlib.contextmanager
def run_lock(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` (an OS file lock, released when the process ends, however it ends)
    while training writes into ``out``; a second ``mas-envs train`` on the same directory is
    refused instead of mixing its files with the first's."""
    import fcntl

    with open(out / ".lock", "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            raise RunError(
                f"{out} is being written by another mas-envs train (pid {holder}); wait for it "
                "to finish or choose another --out"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


# ---------------------------------------------------------------------------------- saving
def save_run(
    out: Path, cfg: TrainConfig, model: Any, venv: Any, stopped: str | None = None
) -> None:
    """Write model.zip, normalize.npz and meta.json, each atomically (meta.json last).
    ``stopped`` says why training ended early (``"SIGINT"``, ``"SIGTERM"``, ``"time
    budget"``); meta.json records it with the step."""
    import gymnasium
    import stable_baselines3
    import torch

    import mas_envs

    core_sc = make_scenario(cfg.scenario)
    layout, obs_dim = run_layout(cfg, core_sc)
    atomic_write(out / "model.zip", lambda p: model.save(p))
    save_normalization(out / "normalize.npz", venv)
    stale = out / "vecnormalize.pkl"  # written by format 2; never read
    if stale.exists():
        stale.unlink()
    meta = {
        "format": RUN_FORMAT,
        "observation_layout": {k: [v.start, v.stop] for k, v in layout.items()},
        "obs_dim": obs_dim,
        "n_agents": core_sc.n_agents,
        "control_dt": core_sc.control_dt,
        "decision_interval": cfg.decision_interval,
        "frame_stack": cfg.frame_stack,
        "num_timesteps": int(model.num_timesteps),
        "complete": stopped is None or stopped == "time budget",
        "interrupted": None
        if stopped in (None, "time budget")
        else {"signal": stopped, "num_timesteps": int(model.num_timesteps)},
        "stopped_by": stopped,
        "tuned_on_suite": _suite_record(cfg.tuned_on_suite),
        "versions": {
            "mas_envs": mas_envs.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
            "gymnasium": gymnasium.__version__,
            "numpy": np.__version__,
        },  # fmt: skip
    }
    write_json(out / "meta.json", meta, indent=2, newline=False)


def _suite_record(version: str | None) -> dict[str, str] | None:
    """``{"suite", "suite_hash"}`` of the benchmark suite a run was tuned against, or None."""
    if version is None:
        return None
    from training.evaluation.suite import get_suite

    return {"suite": version, "suite_hash": get_suite(version).hash()}


def save_checkpoint(out: Path, cfg: TrainConfig, model: Any, venv: Any) -> Path:
    """``checkpoints/<algo>_<N>_steps.zip`` and ``<algo>_normalize_<N>_steps.npz``, each
    written atomically, then the marker ``ckpt_<N>.json`` (also atomic): a checkpoint is
    complete exactly when its marker exists, so a kill during a write never leaves one that
    ``--resume`` would load."""
    d = out / "checkpoints"
    d.mkdir(exist_ok=True)
    n = int(model.num_timesteps)
    model_file = atomic_write(d / f"{cfg.algo}_{n}_steps.zip", lambda p: model.save(p))
    stats = save_normalization(d / f"{cfg.algo}_normalize_{n}_steps.npz", venv)
    marker = {"num_timesteps": n, "model": model_file.name, "normalize": stats.name}
    return write_json(d / f"ckpt_{n}.json", marker, indent=None, newline=False)


def resume_point(out: Path) -> tuple[int, Path, Path]:
    """``(num_timesteps, model, normalize)`` to continue from: the newer of the run's own
    files (``model.zip``, written at the end or on an interrupt) and its newest complete
    checkpoint (after a hard kill)."""
    candidates = []
    final, stats = out / "model.zip", out / "normalize.npz"
    if final.exists() and (out / "meta.json").exists():
        meta = read_meta(out)
        if meta["format"] != RUN_FORMAT:
            raise RunError(
                f"cannot resume {out}: run format {meta['format']!r} is not {RUN_FORMAT!r} (its "
                "normalisation statistics are only in a pickle, which is never loaded); "
                "evaluate it with `mas-envs compare --policy`, or train a new run"
            )
        if not stats.exists():
            raise RunError(f"cannot resume: {stats} is missing beside {final}")
        candidates.append((int(meta["num_timesteps"]), final, stats))
    for marker in (out / "checkpoints").glob("ckpt_*.json"):
        try:
            m = json.loads(marker.read_text())
            model_file, npz = marker.parent / m["model"], marker.parent / m["normalize"]
        except (json.JSONDecodeError, KeyError, TypeError):
            continue  # not a complete marker (or one of the previous format)
        if model_file.exists() and npz.exists() and zipfile.is_zipfile(model_file):
            candidates.append((int(m["num_timesteps"]), model_file, npz))
    if not candidates:
        raise FileNotFoundError(
            f"cannot resume: {out} holds neither a saved model (model.zip + meta.json) nor a "
            "complete checkpoint (checkpoints/ckpt_*.json)"
        )
    return max(candidates, key=lambda c: c[0])
