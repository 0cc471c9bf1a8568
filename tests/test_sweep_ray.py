"""The Ray backend of ``mas-envs sweep`` on a local Ray started by the test: the same files,
bit for bit, as the local backend (runs in CI's clients environment, which has the extra)."""

from __future__ import annotations

import pytest

from tests.helpers import tree
from training.evaluation.sweep import sweep

ray = pytest.importorskip("ray")

ARGS = dict(scenario="paper-fault-attack",
            axes=["faults.gain[0].amplitude=0:0.6:3", "attacks.sensor[0].amplitude=0,0.4"],
            controllers=["adaptive-fuzzy", "pd"], seeds=2, random_init=True, chunk_size=5,
            progress=False, log=lambda s: None)  # fmt: skip


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_backend_writes_exactly_the_local_files(tmp_path, local_ray):
    sweep(**ARGS, out_dir=tmp_path / "local")
    sweep(**ARGS, out_dir=tmp_path / "ray", backend="ray")
    local, on_ray = tree(tmp_path / "local"), tree(tmp_path / "ray")
    assert len([k for k in local if k.startswith("chunks/")]) == 2 * 3 + 1  # 12 episodes / 5
    assert on_ray == local


def test_ray_resume_skips_finished_chunks_and_ends_identical(tmp_path, local_ray):
    sweep(**ARGS, out_dir=tmp_path / "whole")
    part = tmp_path / "part"
    sweep(**ARGS, out_dir=part, backend="ray")
    chunks = sorted((part / "chunks").glob("*.npy"))
    for c in chunks[::2]:  # as if interrupted: half the chunks lost, the final files too
        c.unlink()
    for name in ("sweep.csv", "sweep.json", "summary.md"):
        (part / name).unlink()
    sweep(**ARGS, out_dir=part, backend="ray")
    assert tree(part) == tree(tmp_path / "whole")
