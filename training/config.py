"""The typed training configuration (CleanRL-style ``Args``), loadable from YAML.

Unknown keys are rejected with a "did you mean" hint; every value is range-checked.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, ClassVar

from mas_envs.config.validation import (
    TrainConfigError,
    check_action_limit,
    check_choice,
    check_decision_interval,
    check_range,
    from_data,
    read_yaml,
    to_data,
)

#: the learners of ``mas-envs train``: SB3's, sb3-contrib's TQC, CrossQ and RecurrentPPO, and
#: SAC and TD3 with the sliding term in the actor's loss (:mod:`training.sliding_actor`)
ALGO_NAMES = ("ppo", "sac", "td3", "tqc", "crossq", "recurrent-ppo", "sac-sliding", "td3-sliding")
#: the replay-buffer learners
OFF_POLICY = ("sac", "td3", "tqc", "crossq", "sac-sliding", "td3-sliding")
#: the learners whose actor's objective has the sliding term: the name of the SB3 algorithm
#: they extend
SLIDING = {"sac-sliding": "sac", "td3-sliding": "td3"}
#: the learners with a recurrent (LSTM) policy: a policy carries its state between decisions
RECURRENT = ("recurrent-ppo",)


def _algos() -> dict[str, Any]:
    from stable_baselines3 import PPO, SAC, TD3

    algos = {"ppo": PPO, "sac": SAC, "td3": TD3}
    try:
        from sb3_contrib import TQC, CrossQ, RecurrentPPO
    except ImportError:  # optional: only --algo tqc|crossq|recurrent-ppo needs it
        pass
    else:
        algos.update({"tqc": TQC, "crossq": CrossQ, "recurrent-ppo": RecurrentPPO})
    return algos


class _LazyAlgos(dict):
    def __missing__(self, key: str) -> Any:
        algos = _algos()
        if key not in algos:
            if key in ALGO_NAMES:
                raise KeyError(f"algo {key!r} needs sb3-contrib (pip install sb3-contrib)")
            raise KeyError(f"unknown algo {key!r}; allowed: {', '.join(ALGO_NAMES)}")
        self.update(algos)
        return algos[key]


ALGOS = _LazyAlgos()

#: per-algorithm defaults of the fields left as ``None`` (measured: docs/experiments.md for PPO,
#: docs/offpolicy.md for SAC and TD3)
ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {"timesteps": 2_000_000, "n_envs": 32, "batch_size": 2048, "normalize_reward": False,
            "learning_starts": 0, "eval_freq": 200_000, "action_limit": 1.0,
            "decision_interval": 10},
    "sac": {"timesteps": 100_000, "n_envs": 8, "batch_size": 256, "normalize_reward": False,
            "learning_starts": 0, "eval_freq": 25_000, "action_limit": 0.4,
            "decision_interval": 2},
    "td3": {"timesteps": 100_000, "n_envs": 8, "batch_size": 256, "normalize_reward": False,
            "learning_starts": 0, "eval_freq": 25_000, "action_limit": 1.0,
            "decision_interval": 10, "action_penalty": 1.0},
    "tqc": {"timesteps": 100_000, "n_envs": 8, "batch_size": 256, "normalize_reward": False,
            "learning_starts": 0, "eval_freq": 25_000, "action_limit": 0.4,
            "decision_interval": 10},
    "crossq": {"timesteps": 100_000, "n_envs": 8, "batch_size": 256, "normalize_reward": False,
               "learning_starts": 0, "eval_freq": 25_000, "action_limit": 0.4,
               "decision_interval": 10},
}  # fmt: skip
for _defaults in ALGO_DEFAULTS.values():  # the actor's action penalty is TD3's only
    _defaults.setdefault("action_penalty", 0.0)
    _defaults.setdefault("sliding_weight", 0.0)
ALGO_DEFAULTS["recurrent-ppo"] = dict(ALGO_DEFAULTS["ppo"])  # PPO with an LSTM: PPO's defaults
for _name, _base in SLIDING.items():  # the base learner's defaults and the measured weight
    ALGO_DEFAULTS[_name] = {**ALGO_DEFAULTS[_base], "sliding_weight": 3.0}


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of ``mas-envs train`` (defaults work on this problem; see
    docs/experiments.md and, for SAC and TD3, docs/offpolicy.md).

    General:
        algo: ``ppo``, ``sac``, ``td3`` (Stable-Baselines3's, with the tuned defaults of
            :data:`ALGO_DEFAULTS`), ``sac-sliding``, ``td3-sliding`` (SAC / TD3 with the
            sliding term below in the actor's loss), ``tqc``, ``crossq``
            (sb3-contrib; configured like SAC), ``recurrent-ppo`` (sb3-contrib; PPO with an
            LSTM of ``lstm_hidden_size`` units before the ``net_arch`` layers; the loaded
            policy carries its LSTM state from decision to decision, reset with the episode).
        scenario: training scenario (preset name or YAML path).
        timesteps: total environment steps (one per slot per step: an agent-step in shared mode).
        n_envs: batched envs E (shared mode: E·N slots; central mode: E Gymnasium envs).
        seed: seeds the policy, the envs (env e gets seed + e) and evaluation.
        mode: ``shared`` (one policy for every follower, parameter sharing, decentralised
            execution on the native VecEnv) or ``central`` (one policy acting for all
            followers on the Gymnasium view).
        residual: None or an analytic controller name; the action becomes
            ``clip(a_ctl + residual_scale·a_rl, -1, 1)``.
        residual_scale: scaling of the RL correction (in normalised action units).
        residual_gate: None, or ``[off, on]`` for a base law with a Nussbaum gain: the
            correction is scaled by ``clip((δ − off) / (on − off), 0, 1)``, δ the distance of
            the law's κ from a zero of N(κ) — off while the law's estimate of the
            control direction is unsettled (:mod:`training.residual`; docs/experiments.md).
        decision_interval: control steps per decision k (the action is held for k·control_dt,
            rewards summed). Default per algorithm: 10 — one decision per 0.1 s (with k = 1 a
            single action barely changes the return and plain PPO does not learn) — and 2 for
            SAC, whose plateau is lowest at one decision per 0.02 s (docs/offpolicy.md).
        frame_stack: number of recent decisions' observations the policy sees (each holds the
            previous action), 1 = the current one only; > 1 gives the policy a memory, e.g.
            to identify an unknown or switching control direction.
        action_limit: the action space is ``Box(-s, s)`` with ``s = action_limit`` (commands
            ``|u| <= s·u_max``; docs/model.md §2). SAC, TQC and CrossQ squash into it, so it
            sets the range their exploration and critic cover; default 0.4 for them, 1 for
            PPO and TD3 (:data:`ALGO_DEFAULTS`, measured in docs/offpolicy.md).
        net_arch: hidden layer sizes of policy and value networks.
        use_sde, sde_sample_freq: PPO's generalized state-dependent exploration (SB3): the
            exploration noise is a function of the state, resampled every
            ``sde_sample_freq`` steps (-1: once per rollout), so it is correlated in time.
        log_std_init: initial log std of the Gaussian policy (PPO, SAC, TQC, CrossQ); -2 gives σ ≈ 0.14 in
            normalised units, i.e. about 7 in u (u_max = 50): exploration that does not
            throw the plant out of its ±20 box at once.
        normalize_obs, normalize_reward: VecNormalize switches.
        device: torch device (``cpu``).
    PPO (and RecurrentPPO): learning_rate, n_steps (rollout length per slot), batch_size,
        n_epochs, gamma, gae_lambda, ent_coef, clip_range; lstm_hidden_size (RecurrentPPO).
    SAC / TD3 / TQC / CrossQ: learning_rate, buffer_size, learning_starts, batch_size, train_freq,
        gradient_steps, tau (not CrossQ), gamma, action_noise (TD3 Gaussian σ), action_penalty
        (TD3 only, default 1: its actor maximises ``Q/mean|Q| − action_penalty·|a|²`` instead
        of Q, which keeps it off the action bound it otherwise goes to within 20 k decisions;
        1 rather than 0.3 for the worse seeds, 0.99 against 2.42 over five;
        :class:`training.td3_policy.PenalisedTD3Policy`, docs/offpolicy.md), init_ent_coef (SAC's
        automatically tuned entropy coefficient starts here; SB3's 1.0 — starting at 0.01 was
        measured worse, docs/negative-results/learning.md).
    Sliding term (``sac-sliding``, ``td3-sliding``; shared mode): sliding_weight w > 0 adds
        ``w·mean(min(σ̂'², (λ·e_cap)²))`` to the actor's loss, σ̂' = ė + λ·e (λ = sliding_rate,
        1/s) of the next observation that a one-step model, learned from the replay batches,
        predicts for the actor's action (:mod:`training.sliding_actor`): a well-resolved
        gradient towards the sliding surface where the critic's slope in the action is noise.
        It changes the actor's objective, so the learner has its own name; the critic is the
        algorithm's own. Default w = 3 (only the ``-sliding`` learners accept w > 0), λ = 12:
        over five seeds SSE IQM 0.076 (``sac-sliding``) and 0.092 (``td3-sliding``) on
        ``paper-fault-attack``, against 0.51 and 0.70 for ``sac`` and ``td3``; the term alone,
        without the critic in the actor's loss, tracks as well (docs/offpolicy.md).
    Evaluation: every ``eval_freq`` steps the policy runs on ``eval_scenario`` (with random
        initial states when ``eval_random_init``) for ``eval_seeds`` seeds (1000, 1001, …);
        the docs/model.md §7 metrics go to TensorBoard under ``eval/`` and, with the wall time,
        to ``DIR/eval.jsonl`` (learning curves).
    Fields left ``None`` (timesteps, n_envs, batch_size, normalize_reward, learning_starts,
    eval_freq, action_limit, action_penalty, sliding_weight) take the algorithm's defaults,
    :data:`ALGO_DEFAULTS`.
    Checkpoints: every ``checkpoint_freq`` steps to ``DIR/checkpoints``.
    random_init: train on ``scenario`` with random initial states (its ``random_init``).
    Attacker (``mas-envs attack``): with ``defender`` set (a controller name, a run directory or
        ``package.module:function``) the run trains the *attackers* of the adversary game
        (:func:`mas_envs.adversary_env`) against that defender within ``budget`` (``paper``,
        ``injection``, ``full``), on :class:`~mas_envs.integrations.adversary_vec_env.AdversaryVecEnv`
        (shared mode, ``algo`` ``ppo``), paid per ``attack_objective`` (``reward``: the negative
        of the defenders' team reward; ``tracking``: of its tracking part alone); evaluation
        records the defenders' metrics under the attack on ``scenario``. ``attacker_clock``
        (Hz): the attacker's policy also reads ``sin(2π f t)`` and ``cos(2π f t)`` for each
        frequency f, computed from the ``time`` it observes (:func:`training.attacker.with_clock`),
        so that a periodic attack is a simple function of its input. ``attacker_base``: the
        name of a scripted attack of ``budget`` (:mod:`training.scripted_attacks`) that the
        attacker's action is added to, clipped to [-1, 1]: the attacker starts from that attack
        (its initial mean action is about 0) and learns a correction of it.
    Adversarial training (``mas-envs train --adversary BUDGET``): with ``adversary`` a budget
        name the followers train against attackers that keep learning, in
        ``adversary_rounds`` rounds (RARL's alternation, :mod:`training.adversarial`): an
        attacker trains for ``adversary_timesteps`` more agent-steps against the current
        defender, then the defender for ``timesteps / adversary_rounds`` more against that
        attacker, which attacks the first ``attacked_share`` of the envs (the others meet
        the scenario without the attacker's channels).
    time_budget_s: stop training (and save) after this much wall time, whatever ``timesteps``
        says — for experiments with a CPU-time budget.
    tuned_on_suite: the benchmark suite (``v1``) whose tasks guided the choice of this
        configuration, if any; ``meta.json`` records it with the suite's hash (train/test
        hygiene, docs/benchmark.md). None: tuned on no suite task.
    """

    config_error: ClassVar[type] = TrainConfigError  # what from_data raises for a bad value

    algo: str = "ppo"
    scenario: str = "randomized"
    timesteps: int | None = None
    n_envs: int | None = None
    seed: int = 0
    mode: str = "shared"
    residual: str | None = None
    residual_scale: float = 0.2
    residual_gate: tuple[float, ...] | None = None
    decision_interval: int | None = None
    frame_stack: int = 1
    action_limit: float | None = None
    net_arch: tuple[int, ...] = (64, 64)
    log_std_init: float = -2.0
    normalize_obs: bool = True
    normalize_reward: bool | None = None
    device: str = "cpu"
    learning_rate: float = 3e-4
    gamma: float = 0.99
    batch_size: int | None = None
    n_steps: int = 128
    n_epochs: int = 10
    gae_lambda: float = 0.95
    ent_coef: float = 0.0
    clip_range: float = 0.2
    lstm_hidden_size: int = 64
    use_sde: bool = False
    sde_sample_freq: int = -1
    buffer_size: int = 300_000
    learning_starts: int | None = None
    train_freq: int = 1
    gradient_steps: int = 4
    tau: float = 0.005
    action_noise: float = 0.1
    action_penalty: float | None = None
    sliding_weight: float | None = None
    sliding_rate: float = 12.0
    init_ent_coef: float = 1.0
    eval_freq: int | None = None
    eval_seeds: int = 4
    eval_scenario: str = "paper-fault-attack"
    eval_random_init: bool = True
    checkpoint_freq: int = 250_000
    time_budget_s: float | None = None
    tuned_on_suite: str | None = None
    random_init: bool = False
    defender: str | None = None
    budget: str = "paper"
    attack_objective: str = "reward"
    attacker_clock: tuple[float, ...] | None = None
    attacker_base: str | None = None
    adversary: str | None = None
    adversary_rounds: int = 4
    adversary_timesteps: int = 400_000
    attacked_share: float = 0.5

    def __post_init__(self) -> None:
        check_choice("algo", self.algo, ALGO_NAMES, error=TrainConfigError)
        check_choice("mode", self.mode, ("shared", "central"), error=TrainConfigError)
        for name, value in ALGO_DEFAULTS[self.algo].items():  # fields left None: per algo
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        check_decision_interval(self.decision_interval, error=TrainConfigError)
        check_action_limit(self.action_limit, error=TrainConfigError)
        for name in ("frame_stack", "timesteps", "n_envs", "batch_size", "n_steps", "n_epochs",
                     "buffer_size", "lstm_hidden_size", "train_freq", "gradient_steps", "eval_freq",
                     "eval_seeds", "checkpoint_freq"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise TrainConfigError(
                    f"{name} = {value!r} is not allowed; allowed: an integer >= 1"
                )
        f = self.sde_sample_freq
        if isinstance(f, bool) or not isinstance(f, int) or not (f == -1 or f >= 1):
            raise TrainConfigError(f"sde_sample_freq = {f!r} is not allowed; allowed: -1 or an "
                                   "integer >= 1")  # fmt: skip
        if self.use_sde and self.algo != "ppo":
            raise TrainConfigError(f"use_sde applies to ppo only (algo {self.algo!r})")
        check_range("learning_starts", self.learning_starts, 0, error=TrainConfigError)
        check_range("learning_rate", self.learning_rate, 0.0, low_open=True, error=TrainConfigError)
        check_range("gamma", self.gamma, 0.0, 1.0, low_open=True, error=TrainConfigError)
        check_range("gae_lambda", self.gae_lambda, 0.0, 1.0, error=TrainConfigError)
        check_range("clip_range", self.clip_range, 0.0, low_open=True, error=TrainConfigError)
        check_range("ent_coef", self.ent_coef, 0.0, error=TrainConfigError)
        check_range("tau", self.tau, 0.0, 1.0, low_open=True, error=TrainConfigError)
        check_range("action_noise", self.action_noise, 0.0, error=TrainConfigError)
        check_range("action_penalty", self.action_penalty, 0.0, error=TrainConfigError)
        if self.action_penalty > 0 and self.learner != "td3":
            raise TrainConfigError(
                f"action_penalty = {self.action_penalty!r} applies to td3 only (algo "
                f"{self.algo!r}); allowed for {self.algo}: 0"
            )
        check_range("sliding_weight", self.sliding_weight, 0.0, error=TrainConfigError)
        check_range("sliding_rate", self.sliding_rate, 0.0, low_open=True, error=TrainConfigError)
        if self.sliding_weight > 0 and self.algo not in SLIDING:
            raise TrainConfigError(
                f"sliding_weight = {self.sliding_weight!r} needs algo "
                f"{' or '.join(repr(a) for a in SLIDING)} (algo is {self.algo!r}); allowed for "
                f"{self.algo}: 0"
            )
        if self.algo in SLIDING and not (self.sliding_weight > 0 and self.mode == "shared"):
            raise TrainConfigError(
                f"algo {self.algo!r} needs sliding_weight > 0 and mode 'shared' (the term reads "
                f"each follower's own observation); sliding_weight is {self.sliding_weight!r}, "
                f"mode {self.mode!r} (plain SB3: algo {SLIDING[self.algo]!r})"
            )
        check_range("init_ent_coef", self.init_ent_coef, 0.0, low_open=True, error=TrainConfigError)
        check_range(
            "residual_scale", self.residual_scale, 0.0, 2.0, low_open=True, error=TrainConfigError
        )
        if self.time_budget_s is not None:
            check_range(
                "time_budget_s", self.time_budget_s, 0.0, low_open=True, error=TrainConfigError
            )
        check_range("log_std_init", self.log_std_init, -10.0, 2.0, error=TrainConfigError)
        if not self.net_arch or any(n < 1 for n in self.net_arch):
            raise TrainConfigError(
                f"net_arch = {self.net_arch} is not allowed; allowed: positive layer sizes"
            )
        if self.residual is not None:
            import controllers

            if self.residual not in controllers.CONTROLLERS:
                controllers.make(self.residual, None)  # raises the did-you-mean error
        if self.residual_gate is not None:  # checked here, before a run writes anything
            from training.residual import check_gate

            if self.residual is None:
                raise TrainConfigError("residual_gate needs a residual (a base law to correct)")
            nussbaum = controllers.default_nussbaum(self.residual)
            try:
                gate = check_gate(self.residual_gate, self.residual, nussbaum)
            except ValueError as exc:
                raise TrainConfigError(str(exc)) from None
            object.__setattr__(self, "residual_gate", gate)
        if self.tuned_on_suite is not None:
            from training.evaluation.suite import SUITES

            check_choice(
                "tuned_on_suite", self.tuned_on_suite, tuple(SUITES), error=TrainConfigError
            )
        import mas_envs

        mas_envs.make_scenario(self.scenario)  # a bad scenario fails here, before training
        from training.adversary_config import check_adversary, check_attacker

        if self.defender is not None:
            check_attacker(self, TrainConfigError)
        if self.adversary is not None:
            check_adversary(self, TrainConfigError)
        mas_envs.make_scenario(self.eval_scenario)

    @property
    def attacker(self) -> bool:
        """Whether this run trains the attackers of the adversary game (``defender`` set)."""
        return self.defender is not None

    @property
    def learner(self) -> str:
        """The SB3 / sb3-contrib learner ``algo`` trains with (``sac`` for ``sac-sliding``)."""
        return SLIDING.get(self.algo, self.algo)

    def obs_size(self, obs_dim: int, n_agents: int) -> int:
        """Size of the policy's observation for this mode (and frame stack; an attacker's
        with its clock features)."""
        obs_dim += 2 * len(self.attacker_clock or ())
        return (obs_dim if self.mode == "shared" else obs_dim * n_agents) * self.frame_stack

    # ------------------------------------------------------------------ io
    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        return from_data(cls, data, "")

    def to_dict(self) -> dict[str, Any]:
        return to_data(self)

    @classmethod
    def from_yaml(cls, path: str | Path) -> TrainConfig:
        return cls.from_dict(cls.yaml_data(path))

    @classmethod
    def from_run(cls, path: str | Path) -> TrainConfig:
        """The configuration a run directory's ``config.yaml`` records. A run written before
        ``action_limit`` existed acted in the full range: its missing limit is 1, not today's
        per-algorithm default; likewise a missing ``decision_interval`` is the 10 every run
        had before it had a per-algorithm default, and a missing ``action_penalty`` the 0 of
        every TD3 run before it existed (its actor trained on the plain Q)."""
        data = cls.yaml_data(path)
        data.setdefault("action_limit", 1.0)
        data.setdefault("decision_interval", 10)
        data.setdefault("action_penalty", 0.0)
        return cls.from_dict(legacy_run_config(data, path))

    @staticmethod
    def yaml_data(path: str | Path) -> dict[str, Any]:
        """The mapping in a YAML config file (not yet validated)."""
        data = read_yaml(path, "config file", TrainConfigError)
        if not isinstance(data, dict):
            raise ValueError(f"{path} must hold a mapping of training settings")
        return data

    def to_yaml(self, path: str | Path) -> None:
        import yaml

        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))

    def updated(self, **changes: Any) -> TrainConfig:
        """A copy with ``changes`` (``None`` values ignored). Changing ``algo`` resets the
        per-algorithm defaults that this config did not set explicitly."""
        changes = {k: v for k, v in changes.items() if v is not None}
        data = self.to_dict()
        new_algo = changes.get("algo", self.algo)
        if new_algo != self.algo:
            for name, value in ALGO_DEFAULTS[self.algo].items():
                if data.get(name) == value:
                    data.pop(name)
        return replace(self.from_dict({**data, **changes}))


def legacy_run_config(data: dict[str, Any], path: str | Path) -> dict[str, Any]:
    """A run's recorded config in today's names: a SAC or TD3 run trained with the sliding
    term (``sliding_weight > 0``) is ``sac-sliding`` / ``td3-sliding``; the reward-shaping
    fields (``shaping_weight``, ``shaping_rate``) are dropped when the shaping was off, and a
    run trained with it is refused (the shaping is a research wrapper, ``research/shaping.py``,
    not part of ``mas-envs train``)."""
    data = dict(data)
    weight = data.pop("shaping_weight", 0.0)
    data.pop("shaping_rate", None)
    if weight:
        raise TrainConfigError(
            f"{path}: shaping_weight = {weight!r}: the run was trained with the reward shaping "
            "of research/shaping.py, which mas-envs train does not offer"
        )
    if data.get("algo") in ("sac", "td3") and (data.get("sliding_weight") or 0) > 0:
        data["algo"] = f"{data['algo']}-sliding"
    return data
