"""Work bounds checked before anything is allocated: a command refuses a request that would
exhaust memory or never finish with one clear line, instead of a ``MemoryError`` (or an hour
of swapping) half-way through.

* :data:`MAX_EPISODES` — episodes one command may run (compare: seeds × scenarios ×
  methods; sweep: cells × seeds × methods). 10⁷ episodes of 20 s is about a day of this
  machine's time at the sweep's measured 123 episodes/s.
* :data:`MAX_AXIS_POINTS` — values on one sweep axis.
* :data:`MAX_RECORD_BYTES` — what recording one batch of episodes may hold: ``episodes ×
  steps × followers ×`` :data:`BYTES_PER_AGENT_STEP` (the recorded signals, float64).
"""

from __future__ import annotations

MAX_EPISODES = 10_000_000
MAX_AXIS_POINTS = 100_000
MAX_RECORD_BYTES = 4 * 2**30
#: recorded bytes per follower and control step (about 16 float64 signals)
BYTES_PER_AGENT_STEP = 128


class BudgetError(ValueError):
    """A request larger than the stated bounds; the message says what and how much."""


def check_episodes(n: int, what: str) -> int:
    """``n`` episodes, or :class:`BudgetError` when above :data:`MAX_EPISODES`."""
    if n > MAX_EPISODES:
        raise BudgetError(
            f"{what} asks for {n:,} episodes; at most {MAX_EPISODES:,} run in one command "
            "(split the work, or lower the seeds / grid)"
        )
    return n


def check_record(episodes: int, steps: int, n_agents: int, what: str) -> int:
    """The recorded bytes of ``episodes`` run at once, or :class:`BudgetError` above
    :data:`MAX_RECORD_BYTES`."""
    need = episodes * steps * n_agents * BYTES_PER_AGENT_STEP
    if need > MAX_RECORD_BYTES:
        raise BudgetError(
            f"{what}: recording {episodes:,} episodes of {steps:,} steps x {n_agents} followers "
            f"needs about {need / 2**30:,.1f} GiB; the bound is {MAX_RECORD_BYTES / 2**30:g} GiB "
            "(fewer seeds, or a shorter duration)"
        )
    return need
