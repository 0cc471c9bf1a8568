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
    clock = cfg.attacker_clock or ()
    if any(not (isinstance(f, (int, float)) and 0 < f < float("inf")) for f in clock):
        raise error(f"attacker_clock = {cfg.attacker_clock!r} is not allowed; allowed: "
                    "positive finite frequencies in Hz")  # fmt: skip
    if cfg.attacker_base is not None:
        from training.scripted_attacks import scripted_attack

        try:
            from mas_envs.presets import make_scenario

            duration = make_scenario(cfg.scenario).duration
            scripted_attack(make_budget(cfg.budget), duration, cfg.attacker_base)
        except KeyError as exc:
            raise error(exc.args[0]) from None
    wrong = {"algo": (cfg.algo, "ppo"), "mode": (cfg.mode, "shared"),
             "residual": (cfg.residual, None), "frame_stack": (cfg.frame_stack, 1)}  # fmt: skip
    for name, (value, allowed) in wrong.items():
        if value != allowed:
            raise error(f"{name} = {value!r} is not allowed for an attacker run (defender "
                        f"{cfg.defender!r}); allowed: {allowed!r}")  # fmt: skip


def check_adversary(cfg: Any, error: type[Exception]) -> None:
    """Adversarial training: a known budget, shared mode, whole rounds, a share in [0, 1]."""
    for name in ("attacker_clock", "attacker_base"):
        if getattr(cfg, name) and cfg.defender is None:
            raise error(f"{name} = {getattr(cfg, name)!r} is for attacker runs (defender set), "
                        "not for the followers")  # fmt: skip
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
