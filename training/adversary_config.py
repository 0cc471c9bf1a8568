"""The checks of a :class:`~training.config.TrainConfig` that trains in the adversary game
(an attacker run of ``mas-envs attack``, or ``mas-envs train --adversary``), and the
observation layout of a run's slot."""

from __future__ import annotations

from typing import Any

from mas_envs.config.validation import check_choice, check_range


def check_attacker(cfg: Any, error: type[Exception]) -> None:
    """An attacker run: a known budget and game, a named defender, PPO in shared mode, nothing
    of the followers' (residual, frame stack)."""
    from mas_envs.adversary import OBJECTIVES, BudgetError, make_budget

    try:
        make_budget(cfg.budget)
    except BudgetError as exc:
        raise error(str(exc)) from None
    check_choice("attack_objective", cfg.attack_objective, OBJECTIVES, error=error)
    if not isinstance(cfg.defender, str) or not cfg.defender:
        raise error(f"defender = {cfg.defender!r} is not allowed; allowed: a controller name, a "
                    "run directory or package.module:function")  # fmt: skip
    wrong = {"algo": (cfg.algo, "ppo"), "mode": (cfg.mode, "shared"),
             "residual": (cfg.residual, None), "frame_stack": (cfg.frame_stack, 1)}  # fmt: skip
    for name, (value, allowed) in wrong.items():
        if value != allowed:
            raise error(f"{name} = {value!r} is not allowed for an attacker run (defender "
                        f"{cfg.defender!r}); allowed: {allowed!r}")  # fmt: skip


def check_adversary(cfg: Any, error: type[Exception]) -> None:
    """Adversarial training: a known budget, shared mode, whole rounds, a share in [0, 1]."""
    from mas_envs.adversary import BudgetError, make_budget

    try:
        make_budget(cfg.adversary)
    except BudgetError as exc:
        raise error(str(exc).replace("budget", "adversary budget", 1)) from None
    if cfg.defender is not None or cfg.mode != "shared":
        raise error(f"adversary = {cfg.adversary!r} trains the followers in shared mode; mode is "
                    f"{cfg.mode!r}, defender {cfg.defender!r} (allowed: mode 'shared', no "
                    "defender)")  # fmt: skip
    for name in ("adversary_rounds", "adversary_timesteps"):
        v = getattr(cfg, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise error(f"{name} = {v!r} is not allowed; allowed: an integer >= 1")
    check_range("attacked_share", cfg.attacked_share, 0.0, 1.0, error=error)


def run_layout(cfg: Any, scenario: Any) -> tuple[dict[str, slice], int]:
    """The observation layout and size of one slot of ``cfg``'s run: a follower's on
    ``scenario``, or an attacker's (:func:`mas_envs.adversary.attacker_layout`)."""
    if cfg.attacker:
        from mas_envs.adversary import attacker_layout

        layout = attacker_layout(scenario.order)
        return layout, max(v.stop for v in layout.values())
    return dict(scenario.observation_layout), scenario.obs_dim
