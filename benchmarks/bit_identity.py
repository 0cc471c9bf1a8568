"""Does the working tree give the same bits as an earlier commit? Rollouts and metrics, both
versions in one process.

Exports the packages at ``REF`` under new names
(:func:`ab_inprocess.export`), runs the same rollouts with both and compares every recorded
array (states, errors, measured states, commands, rewards, signals, estimates, divergence)
and every §7 metric byte for byte (NaN equal to NaN). The cases cover every preset once, six
controllers and batches of 1 to 70 envs, among them a DoS attack, a direction switch and two
batches in which every env diverges.

Usage: ``python benchmarks/bit_identity.py REF``; exits 1 when anything differs.
"""

from __future__ import annotations

import importlib
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ab_inprocess  # noqa: E402

#: (controller, preset, seeds)
CASES = (
    ("adaptive-fuzzy", "paper-fault-attack", 3), ("smc-paper", "severe-fault", 2),
    ("adaptive-fuzzy-nussbaum", "direction-switch", 70), ("pd", "randomized", 5),
    ("adaptive-fuzzy", "dos", 65), ("smc-paper", "reversed-direction", 4),
    ("conventional", "randomized-direction", 6), ("zero", "paper-nominal", 1),
    ("adaptive-fuzzy", "randomized-graph", 9), ("pd", "randomized-graph", 3),
)  # fmt: skip
FIELDS = ("state", "error", "x_measured", "u_commanded", "u_applied", "reward", "diverged",
          "diverged_step")  # fmt: skip


def differences(a, b) -> list[str]:
    """The names of the arrays and metrics in which rollouts ``a`` and ``b`` differ."""
    same = lambda x, y: np.array_equal(x, y, equal_nan=True)  # noqa: E731
    out = [f for f in FIELDS if not same(getattr(a, f), getattr(b, f))]
    for group in ("signals", "estimates"):
        ga, gb = getattr(a, group), getattr(b, group)
        out += [f"{group}.{k}" for k in sorted(set(ga) | set(gb))
                if k not in ga or k not in gb or not same(ga[k], gb[k])]  # fmt: skip
    ma, mb = a.metrics(), b.metrics()
    out += [f"metric {k}" for k in ma if not same(ma[k], mb[k])]
    return out


def main(argv: list[str] | None = None) -> int:
    ref = (argv if argv is not None else sys.argv[1:])[0]
    with tempfile.TemporaryDirectory(prefix="bits-") as tmp:
        old_ev = ab_inprocess.export(ref, Path(tmp))
        sys.path.insert(0, tmp)
        sys.path.insert(0, str(ab_inprocess.ROOT))
        old = importlib.import_module(f"{old_ev}.rollout").rollout
        new = importlib.import_module(f"{ab_inprocess.EVALUATION}.rollout").rollout
        bad = 0
        for pol, preset, n in CASES:
            a, b = old(pol, preset, n), new(pol, preset, n)
            diff = differences(a, b)
            bad += len(diff)
            print(f"{pol:24s} {preset:22s} E = {n:3d}  diverged {int(b.diverged.sum()):3d}  "
                  f"{'same bits' if not diff else 'DIFFERS: ' + ', '.join(diff)}")  # fmt: skip
    print(f"{ref} against the working tree: {bad} difference(s)")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
