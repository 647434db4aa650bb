"""Training: a tiny run learns, checkpoints, resumes and exports; DDP through torchrun (gloo)."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from core.data.synthetic import desk_group  # noqa: E402
from core.field.descriptor import DescriptorField, load_field  # noqa: E402
from core.scene.keypoints import build_keypoint_scene  # noqa: E402
from core.scene.scene import Scene  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TINY = ["--network", json.dumps({"layers": 1, "ff": 32, "out_dim": 32}), "--rooms", "6,2,1",
        "--batch-triplets", "2", "--queries", "8", "--val-triplets", "2", "--threads", "1"]


def run(*args: str, launcher: list[str] | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    cmd = (launcher or [sys.executable, "-m"]) + ["core.train", *args]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)


@pytest.mark.slow
def test_train_checkpoint_resume_export(tmp_path):
    out, cache = tmp_path / "run", tmp_path / "cache"
    res = run("--out", str(out), "--cache", str(cache), "--iterations", "4", "--checkpoint-every", "2",
              "--validate-every", "2", *TINY)
    assert res.returncode == 0, res.stderr[-2000:]
    history = json.loads((out / "history.json").read_text())
    assert [h["step"] for h in history] == [2, 4]
    assert all(np.isfinite(h["loss"]) and 0.0 <= h["val_accuracy"] <= 1.0 for h in history)
    assert "loss" in res.stderr and "acc" in res.stderr          # the progress bar
    # resume continues from the checkpoint instead of starting again
    res = run("--out", str(out), "--cache", str(cache), "--iterations", "6", "--checkpoint-every", "2",
              "--validate-every", "2", *TINY)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "resumed from step 4" in res.stdout
    assert [h["step"] for h in json.loads((out / "history.json").read_text())] == [2, 4, 6]
    # the export is a plain array file the numpy field evaluates
    w = load_field(out / "field.npz")
    assert w.meta["trained"] is True and w.meta["step"] == 6 and w.config.layers == 1
    kp, _ = build_keypoint_scene(Scene(tuple(desk_group((0.0, 0.0), 0.0, np.random.default_rng(0)))))
    d = DescriptorField(w).describe(kp, kp.points[:10])
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-5)
    # fine-tuning starts from that file's weights, here on context triplets only
    tuned = tmp_path / "tuned"
    res = run("--out", str(tuned), "--cache", str(cache), "--iterations", "2", "--checkpoint-every", "2",
              "--validate-every", "2", "--init", str(out / "field.npz"), "--context-negatives", "1",
              *TINY[2:])
    assert res.returncode == 0, res.stderr[-2000:]
    t = load_field(tuned / "field.npz")
    assert t.config == w.config and t.meta["train_config"]["context_negatives"] == 1.0
    assert t.meta["train_config"]["init"] == str(out / "field.npz")
    assert any(not np.array_equal(t.arrays[k], w.arrays[k]) for k in w.arrays)
    # a pair bias may be added to the initial network; a parameter of another size may not
    paired = tmp_path / "paired"
    res = run("--out", str(paired), "--cache", str(cache), "--iterations", "2", "--checkpoint-every", "2",
              "--validate-every", "2", "--init", str(out / "field.npz"),
              "--network", json.dumps({"pair_hidden": 8}), "--hard-negatives", "0.5", *TINY[2:])
    assert res.returncode == 0, res.stderr[-2000:]
    paired_field = load_field(paired / "field.npz")
    assert paired_field.arrays["pair.w2"].shape == (w.config.layers * w.config.heads, 8)
    assert paired_field.meta["train_config"]["hard_negatives"] == 0.5
    res = run("--out", str(tuned), "--init", str(out / "field.npz"), "--network", json.dumps({"ff": 64}))
    assert res.returncode == 2 and "--init: parameter 'layer0.ff.w1'" in res.stderr


def free_port() -> int:
    """A local TCP port nobody listens on now (two test runs on one machine must not share
    a fixed rendezvous port)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_ddp_two_processes_gloo(tmp_path):
    out = tmp_path / "ddp"
    launcher = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
                "--master_port", str(free_port()), "-m"]
    res = run("--out", str(out), "--cache", str(tmp_path / "cache"), "--iterations", "2",
              "--checkpoint-every", "2", "--validate-every", "2", "--no-resume", *TINY, launcher=launcher)
    assert res.returncode == 0, res.stderr[-3000:]
    assert load_field(out / "field.npz").meta["step"] == 2


def test_cuda_request_without_gpu_is_one_clear_error(tmp_path):
    if torch.cuda.is_available():
        pytest.skip("a GPU is present: --device cuda is valid here")
    res = run("--out", str(tmp_path), "--device", "cuda", "--iterations", "1")
    assert res.returncode == 2 and "no CUDA device" in res.stderr
