"""Plain comparators (docs/model.md §6.4): ``pd`` and ``zero``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from controllers.base import Policy
from mas_envs.config.validation import GainsError, check_range, from_data


@dataclass(frozen=True)
class PDGains:
    """``u = ÿ_r - kp·e - kd·ė`` with ė from measured signals."""

    config_error: ClassVar[type] = GainsError  # what from_data raises for a bad gain

    kp: float = 25.0
    kd: float = 10.0

    def __post_init__(self) -> None:
        check_range("kp", self.kp, 0.0, error=GainsError)
        check_range("kd", self.kd, 0.0, error=GainsError)


class PDController(Policy):
    """``pd``: feed-forward ÿ_r − K_p e − K_d ė_measured (m = 2; for m > 2 the derivative
    term uses x̄_2 − ẏ_r and the feed-forward y_r^(m)). In graph mode e is ε_i and
    ė = d_i x̄_i2 − Σ_j a_ij x̄_j2 − b_i ẏ_r from received values."""

    name = "pd"

    def __init__(self, layout, scenario, n_envs: int = 1, **gains):
        self.gains = from_data(PDGains, gains, "gains")
        super().__init__(layout, scenario, n_envs)

    def _control(self, obs):
        x = self.obs_field(obs, "x_measured")
        ref = self.obs_field(obs, "ref")
        e = self.obs_field(obs, "error_measured")[..., 0]
        if self.scenario.graph.mode == "graph":
            coupled, deg, b = self.neighbour_terms(obs, 1)
            e_dot = (deg + b) * x[..., 1] - coupled - b * ref[..., 1]
            ff = np.where(b > 0, ref[..., self.m], 0.0)
        else:
            e_dot = x[..., 1] - ref[..., 1]
            ff = ref[..., self.m]
        return ff - self.gains.kp * e - self.gains.kd * e_dot


class ZeroController(Policy):
    """``zero``: u = 0, the sanity floor."""

    name = "zero"

    def __init__(self, layout, scenario, n_envs: int = 1, **gains):
        if gains:
            raise ValueError(f"zero takes no gains, got {sorted(gains)}")
        super().__init__(layout, scenario, n_envs)

    def _control(self, obs):
        return np.zeros(obs.shape[:2])
