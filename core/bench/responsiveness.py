"""``python -m core.bench.responsiveness``: the field's bucket threads against another
Python thread's wait (JSON; the measurement behind ``descriptor.BUCKET_THREADS``).

Every bucket thread holds the GIL for part of its work, so a thread that wants to
run meanwhile (Blender's UI, while the estimate runs in the background) waits
longer the more of them there are. The field is the trained network's (preset
``trained``): the hand-crafted field of the default preset has no bucket threads.
Per thread count: the time of ``--rounds``
fields of ``--queries`` reference keypoints of the benchmark's 1,000-object room,
and the delay beyond a 1 ms sleep of a thread waking every millisecond meanwhile
(median, 99th percentile, maximum, in ms).
"""
from __future__ import annotations

import argparse
import json
import threading
import time

import numpy as np

from ..field.descriptor import BUCKET_THREADS, DescriptorField, load_field
from ..preset import load_preset
from ..scene.keypoints import build_keypoint_scene
from ..threads import SINGLE_THREADED_BLAS, available_cores
from .fixture import fixture

TICK_S = 0.001


def ticker(stop: threading.Event, delays: list[float]) -> threading.Thread:
    """A started thread that sleeps ``TICK_S`` until ``stop``, appending each wake-up's
    delay (seconds) to ``delays``."""
    def tick() -> None:
        while not stop.is_set():
            start = time.perf_counter()
            time.sleep(TICK_S)
            delays.append(time.perf_counter() - start - TICK_S)

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    return thread


def measure(field: DescriptorField, kp, queries: np.ndarray, rounds: int) -> dict[str, float]:
    field.describe(kp, queries[:200])                   # warm-up: weights fused, pools started
    stop, delays = threading.Event(), []
    waiting = ticker(stop, delays)
    start = time.perf_counter()
    for _ in range(rounds):
        field.describe(kp, queries)
    seconds = time.perf_counter() - start
    stop.set()
    waiting.join()
    ms = np.array(delays or [0.0]) * 1e3
    return {"seconds": round(seconds, 3), "wait_ms_p50": round(float(np.percentile(ms, 50)), 2),
            "wait_ms_p99": round(float(np.percentile(ms, 99)), 2), "wait_ms_max": round(float(ms.max()), 2)}


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m core.bench.responsiveness",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=8000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", default="1,2,4,8")
    args = parser.parse_args()
    preset = load_preset("trained")
    weights = load_field(preset.field_path)
    _, reference = fixture(1000)
    kp, _ = build_keypoint_scene(reference, preset.keypoints_per_object)
    queries = kp.points[:args.queries]
    runs = {n: measure(DescriptorField(weights, threads=int(n)), kp, queries, args.rounds)
            for n in args.threads.split(",") if n}
    print(json.dumps({"cores": available_cores(), "single_threaded_blas": SINGLE_THREADED_BLAS.active,
                      "default_cap": BUCKET_THREADS, "queries": len(queries), "rounds": args.rounds,
                      "by_bucket_threads": runs}, indent=1))


if __name__ == "__main__":
    main()
