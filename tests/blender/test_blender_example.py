"""The README's main job: example rooms -> batch -> result .blend, report and a before/after image."""
from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_main_job_writes_the_result_blend_report_and_image(tmp_path):
    done = subprocess.run([sys.executable, "examples/run_example.py", "--out-dir", str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json", "result.blend", "result.png",
                                                           "rooms.blend", "truth.json"]
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["status"] == "mapped" and len(report["transferred"]["objects"]) == 2
    png = (tmp_path / "result.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png[16:24])                  # the IHDR chunk
    assert width > 1200 and height > 400 and len(png) > 20_000         # two drawn panels, not a blank

