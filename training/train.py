"""``mas-envs train``: Stable-Baselines3 training on the environment, read top to bottom.

1. the configuration (:class:`~training.config.TrainConfig`; ``--config`` YAML overrides,
   command-line flags override both), written to ``DIR/config.yaml`` before anything runs;
2. the vectorised env: the native :class:`~mas_envs.integrations.vec_env.MultiAgentVecEnv` (shared
   mode) or a DummyVecEnv of the Gymnasium view (central mode), under VecMonitor and
   VecNormalize;
3. the SB3 model (PPO / SAC / TD3), TensorBoard logging in ``DIR/tb``;
4. callbacks: checkpoints, and an evaluation that runs the current policy through the same
   :func:`~training.evaluation.rollout.rollout` as the analytic controllers and logs the docs/model.md §7
   metrics under ``eval/``;
5. ``DIR/model.zip``, ``DIR/normalize.npz`` (every normalisation statistic, plain arrays) and
   ``DIR/meta.json`` — the run directory of :mod:`training.run_dir`, read back without pickle.

``--resume DIR`` continues a run from its files up to ``--timesteps`` in total.
"""

from __future__ import annotations

import contextlib
import json
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs.files import atomic_write, check_out_dir, check_path, write_manifest
from training.config import TrainConfig
from training.model import build_model
from training.run_dir import (
    load_model,
    restore_normalization,
    resume_point,
    run_lock,
    save_checkpoint,
    save_run,
)


# ---------------------------------------------------------------------------------- envs
def make_vec_env(cfg: TrainConfig, n_envs: int | None = None, seed: int | None = None,
                 opponent: Any = None):  # fmt: skip
    """The (unnormalised) VecEnv for ``cfg``, seeded; ``opponent`` the attacker of an
    adversarial training (``cfg.adversary``)."""
    n_envs = n_envs or cfg.n_envs
    overrides = {"random_init": True} if cfg.random_init else {}
    if cfg.adversary is not None:
        from mas_envs.integrations.adversary_vec_env import DefenderVecEnv
        from training.residual import ResidualPolicy

        venv = DefenderVecEnv(
            cfg.scenario, opponent, cfg.adversary, n_envs=n_envs,
            decision_interval=cfg.decision_interval,
            attacker_interval=getattr(opponent, "decision_interval", 10),
            attacked_share=cfg.attacked_share, **overrides,
        )  # fmt: skip
        if cfg.residual:
            venv.action_transform = ResidualPolicy.from_config(cfg, venv.core, n_envs=n_envs)
    elif cfg.attacker:
        from mas_envs.integrations.adversary_vec_env import AdversaryVecEnv

        venv = AdversaryVecEnv(cfg.scenario, cfg.defender, cfg.budget, n_envs=n_envs,
                               decision_interval=cfg.decision_interval,
                               objective=cfg.attack_objective, **overrides)  # fmt: skip
    elif cfg.mode == "shared":
        from mas_envs.integrations.vec_env import MultiAgentVecEnv
        from training.residual import ResidualPolicy

        venv = MultiAgentVecEnv(
            cfg.scenario, n_envs=n_envs, decision_interval=cfg.decision_interval,
            action_limit=cfg.action_limit, **overrides,
        )  # fmt: skip
        if cfg.residual:
            venv.action_transform = ResidualPolicy.from_config(cfg, venv.core, n_envs=n_envs)
    else:
        from stable_baselines3.common.vec_env import DummyVecEnv

        from training.residual import make_central_env

        venv = DummyVecEnv([lambda: make_central_env(cfg) for _ in range(n_envs)])
    venv.seed(cfg.seed if seed is None else seed)
    if cfg.attacker and (cfg.attacker_clock or cfg.attacker_base):
        from training.attacker import attacker_vec_env

        venv = attacker_vec_env(venv, cfg)
    if cfg.frame_stack > 1:
        from stable_baselines3.common.vec_env import VecFrameStack

        venv = VecFrameStack(venv, cfg.frame_stack)
    return venv


def _wrap(cfg: TrainConfig, venv, stats: Path | None = None):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecNormalize(
        VecMonitor(venv), norm_obs=cfg.normalize_obs, norm_reward=cfg.normalize_reward,
        gamma=cfg.gamma,
    )  # fmt: skip
    return venv if stats is None else restore_normalization(venv, stats)


# ---------------------------------------------------------------------------------- callbacks
def _callbacks(cfg: TrainConfig, out: Path, venv, stop: dict, wall_offset: float = 0.0):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    class MetricsEval(BaseCallback):
        """Every ``eval_freq`` steps: the current policy through :func:`rollout`, §7 metrics
        logged under ``eval/`` (and appended to ``DIR/eval.jsonl``)."""

        def __init__(self) -> None:
            super().__init__()
            self.next_eval = cfg.eval_freq

        def _on_training_start(self) -> None:
            # on --resume num_timesteps does not start at 0: continue the schedule from there
            self.next_eval = (self.num_timesteps // cfg.eval_freq + 1) * cfg.eval_freq
            self.t0 = time.perf_counter() - wall_offset

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                self.next_eval = (self.num_timesteps // cfg.eval_freq + 1) * cfg.eval_freq
                record = evaluate(cfg, self.model, venv)
                for key, value in record.items():
                    if key != "timesteps":
                        self.logger.record(f"eval/{key}", value)
                wall = time.perf_counter() - self.t0  # training wall time, evaluations included
                line = {"timesteps": int(self.num_timesteps), "wall_s": round(wall, 2), **record}
                with (out / "eval.jsonl").open("a") as f:
                    f.write(json.dumps(line) + "\n")
            return True

    class TimeBudget(BaseCallback):
        """Stops ``learn`` once ``cfg.time_budget_s`` of wall time has passed."""

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if cfg.time_budget_s is None or time.perf_counter() - self.t0 < cfg.time_budget_s:
                return True
            stop.setdefault("budget", True)
            return False

    class Checkpoints(BaseCallback):
        """Every ``checkpoint_freq`` steps: :func:`save_checkpoint`."""

        def _on_training_start(self) -> None:
            self.next = (self.num_timesteps // cfg.checkpoint_freq + 1) * cfg.checkpoint_freq
            if cfg.attacker and self.num_timesteps == 0:  # the untrained attacker is a candidate
                save_checkpoint(out, cfg, self.model, venv)  # (training/attacker_selection.py)

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.next = (self.num_timesteps // cfg.checkpoint_freq + 1) * cfg.checkpoint_freq
                save_checkpoint(out, cfg, self.model, venv)
            return True

    class StopOnSignal(BaseCallback):
        """Ends ``learn`` at the next step once SIGINT or SIGTERM arrived."""

        def _on_step(self) -> bool:
            return stop.get("signal") is None

    return CallbackList([Checkpoints(), MetricsEval(), TimeBudget(), StopOnSignal()])


def evaluate(cfg: TrainConfig, model, venv) -> dict[str, float]:
    """Deterministic rollout of ``model`` on ``cfg.eval_scenario`` for ``cfg.eval_seeds`` seeds:
    the means over seeds of the team metrics (docs/model.md §7). An episode that never settles
    counts with the scenario's duration as settling time; one that diverged with the worst
    finite values the scenario allows (SSE ``x_limit``, IAE ``x_limit·duration``, control
    effort ``u_max·sqrt(duration)``), so a learning curve stays finite and diverging is worst."""
    import mas_envs
    from training.evaluation.rollout import rollout
    from training.policy import LearnedPolicy

    if cfg.attacker:
        from training.attacker import evaluate_attacker

        return evaluate_attacker(cfg, model, venv)
    train_sc = mas_envs.make_scenario(cfg.scenario)
    norm = None
    if cfg.normalize_obs:
        rms = venv.obs_rms
        norm = {
            "mean": rms.mean,
            "var": rms.var,
            "epsilon": venv.epsilon,
            "clip_obs": venv.clip_obs,
        }
    pol = LearnedPolicy(model, cfg, norm, train_sc.observation_layout, train_sc, name=cfg.algo)
    eval_sc = mas_envs.make_scenario(cfg.eval_scenario)
    if cfg.eval_random_init:
        eval_sc = eval_sc.replace(random_init=True)
    run = rollout(pol, eval_sc, list(range(1000, 1000 + cfg.eval_seeds)), record_estimates=False)
    m = run.metrics()
    T, x_lim = float(eval_sc.duration), float(eval_sc.x_limit)

    def mean(v, worst: float) -> float:  # a diverged / never-settling episode counts as `worst`
        return float(np.mean(np.where(np.isfinite(v), v, worst)))

    return {
        "settling_time": mean(m["team_settling_time"], T),  # never settles: the whole episode
        "steady_state_error": mean(m["team_steady_state_error"], x_lim),  # |e| at divergence
        "control_effort": mean(m["team_control_effort"], eval_sc.u_max * np.sqrt(T)),  # CE at u_max
        "iae": mean(m["team_iae"], x_lim * T),
        "diverged": float(np.mean(m["diverged"])),
        "mean_return": float(run.reward.sum(axis=-1).mean()),
    }


# ---------------------------------------------------------------------------------- train
@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` did: the run directory, the step count reached, this call's
    wall time and, when SIGINT / SIGTERM ended it early (after saving), the signal's name."""

    out: Path
    timesteps: int
    wall_s: float
    stopped_by: str | None = None


def train(
    cfg: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress_bar: bool = True,
    opponent: Any = None,
) -> TrainResult:
    """Train per ``cfg`` into ``out`` (or continue the run there when ``resume``).

    SIGINT or SIGTERM during training stops it at the next step and saves the model,
    normalisation statistics, config and ``meta.json`` (``interrupted``: the signal and step);
    ``--resume`` continues from there, or from the newest complete checkpoint after a hard
    kill. A second signal acts at once. Returns a :class:`TrainResult` (``stopped_by``: the
    signal's name when one ended the run). ``opponent``: the attacker the followers train
    against (one phase of :func:`training.adversarial.train_adversarial`).
    """
    if resume:
        out = check_path(out, "--resume")
        start = resume_point(out)
    else:
        out = check_out_dir(out, "train", replace=False)
        start = None
        if (out / "model.zip").exists():
            raise FileExistsError(
                f"{out} already holds a trained run; use --resume {out} or another --out"
            )
    out.mkdir(parents=True, exist_ok=True)
    with run_lock(out):
        return _train_locked(cfg, out, resume, start, progress_bar, opponent)


def _train_locked(
    cfg: TrainConfig, out: Path, resume: bool, start, progress_bar: bool, opponent: Any = None
) -> TrainResult:
    if not resume:
        write_manifest(out, "train")
    atomic_write(out / "config.yaml", cfg.to_yaml)
    venv = _wrap(cfg, make_vec_env(cfg, opponent=opponent), start[2] if start else None)
    if start:
        model = load_model(start[1], cfg, venv, cfg.device, out / "tb")
        _drop_evaluations_after(out, int(model.num_timesteps))
    else:
        model = build_model(cfg, venv, out / "tb")
    remaining = cfg.timesteps - int(model.num_timesteps)
    if remaining <= 0:
        print(
            f"{out}: already trained for {model.num_timesteps} >= {cfg.timesteps} steps; nothing to do"
        )
        return TrainResult(out, int(model.num_timesteps), 0.0)
    t0 = time.perf_counter()
    run_name = f"{Path(str(cfg.scenario)).stem}__{cfg.algo}__{cfg.seed}__{int(time.time())}"
    stop: dict[str, Any] = {}
    callbacks = _callbacks(cfg, out, venv, stop, _wall_so_far(out) if resume else 0.0)
    with _stop_on_signals(stop):
        model.learn(remaining, callback=callbacks, progress_bar=progress_bar,
                    tb_log_name=run_name, reset_num_timesteps=not resume)  # fmt: skip
    wall = time.perf_counter() - t0
    sig = stop.get("signal")
    save_run(out, cfg, model, venv, stopped=sig or ("time budget" if stop.get("budget") else None))
    line = {"timesteps": int(model.num_timesteps), "wall_s": wall, "resumed": resume,
            "from_timesteps": start[0] if start else 0, "stopped_by": sig}  # fmt: skip
    with (out / "train_log.jsonl").open("a") as f:
        f.write(json.dumps(line) + "\n")
    if sig:
        print(f"interrupted by {sig} at step {model.num_timesteps}: saved model.zip, normalisation "
              f"statistics, config.yaml and meta.json in {out}; continue with "
              f"`mas-envs train --resume {out}`")  # fmt: skip
    else:
        print(f"trained {cfg.algo} for {model.num_timesteps} steps in {wall:.0f} s; wrote "
              f"{out / 'model.zip'}")  # fmt: skip
    return TrainResult(out, int(model.num_timesteps), wall, sig)


@contextlib.contextmanager
def _stop_on_signals(stop: dict):
    """SIGINT / SIGTERM set ``stop["signal"]`` (training then ends at its next step and is
    saved); the handler then steps aside so a second signal acts as usual."""
    previous = {}

    def handler(signum, frame):
        stop["signal"] = signal.Signals(signum).name
        for s, h in previous.items():
            signal.signal(s, h)

    try:
        for s in (signal.SIGINT, signal.SIGTERM):
            previous[s] = signal.signal(s, handler)
    except ValueError:  # not in the main thread: no signal handling
        pass
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _drop_evaluations_after(out: Path, step: int) -> None:
    """Resuming from a checkpoint: the evaluations logged after it belong to the lost work."""
    log = out / "eval.jsonl"
    if log.exists():
        lines = [ln for ln in log.read_text().splitlines() if ln.strip()]
        kept = [ln for ln in lines if json.loads(ln)["timesteps"] <= step]
        if len(kept) != len(lines):
            atomic_write(log, lambda p: p.write_text("".join(k + "\n" for k in kept)))


def _wall_so_far(out: Path) -> float:
    """Training wall time of the earlier parts of a resumed run (``train_log.jsonl``)."""
    log = out / "train_log.jsonl"
    if not log.exists():
        return 0.0
    return sum(json.loads(line).get("wall_s", 0.0) for line in log.read_text().splitlines() if line)
