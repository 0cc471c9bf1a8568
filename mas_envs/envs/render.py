"""``render_mode="rgb_array"``: a plot of the trajectories so far (outputs vs leader, inputs)."""

from __future__ import annotations

import numpy as np


class TrajectoryRecorder:
    """Keeps (t, y_r, y_i, u_i) of the current episode for rendering."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.t: list[float] = []
        self.y_r: list[float] = []
        self.y: list[np.ndarray] = []
        self.u: list[np.ndarray] = []

    def add(self, t: float, y_r: float, y: np.ndarray, u: np.ndarray | None) -> None:
        self.t.append(float(t))
        self.y_r.append(float(y_r))
        self.y.append(np.array(y, float))
        self.u.append(np.zeros_like(y) if u is None else np.array(u, float))


def render_rgb(
    rec: TrajectoryRecorder, title: str = "", width: int = 640, height: int = 480
) -> np.ndarray:
    """``(height, width, 3)`` uint8 image of outputs y_i vs y_r (top) and inputs u_i (bottom)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax_y, ax_u = fig.subplots(2, 1, sharex=True)
    t = np.asarray(rec.t)
    if len(t):
        y = np.stack(rec.y)
        u = np.stack(rec.u)
        ax_y.plot(t, rec.y_r, "k--", lw=2, label="leader $y_r$")
        for i in range(y.shape[1]):
            ax_y.plot(t, y[:, i], lw=1, label=f"$y_{i + 1}$")
            ax_u.step(t, u[:, i], where="post", lw=1)
        ax_y.legend(loc="upper right", fontsize=7, ncol=3)
    ax_y.set_ylabel("output")
    ax_u.set_ylabel("applied input $u_i$")
    ax_u.set_xlabel("t [s]")
    ax_y.set_title(title, fontsize=9)
    fig.tight_layout()
    canvas.draw()
    buf = np.asarray(canvas.buffer_rgba())
    return buf[..., :3].copy()


def check_render_mode(render_mode: str | None) -> str | None:
    if render_mode not in (None, "rgb_array"):
        raise ValueError(
            f"render_mode = {render_mode!r} is not supported; allowed: None, 'rgb_array'"
        )
    return render_mode


def render_episode(env, mode: str | None = None) -> np.ndarray | None:
    """``env.render()`` of the single-env facades: the plot, or a warning without a mode.
    ``mode`` is accepted for wrappers that still pass one (RLlib's); it must agree with
    ``render_mode``."""
    if mode is not None and mode != env.render_mode:
        raise ValueError(
            f"render(mode={mode!r}) but the env was made with render_mode={env.render_mode!r}"
        )
    if env.render_mode is None:
        import gymnasium

        gymnasium.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
        return None
    return render_rgb(env._recorder, title=f"{env.scenario.name}  t = {env.core.time[0]:.2f} s")
