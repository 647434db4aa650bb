"""``python -m core.bench``: speed of the estimator on seeded fixtures, as JSON (issue 16).

Fixture: a region of 3 objects (50 keypoints each) mapped into a reference room
of 30 objects, top-5 maps, with ``--preset``'s field (default: the bundled
default preset's). Per backend: per-phase medians (in process, imports and
weight loading excluded), the second estimate against the same reference, the
field's queries and seconds, and for a network field its achieved FLOP/s on
the queries it actually evaluated against a matrix multiply measured in the
same run, also by the size of the calls (``metered.py``; with the field's
bucket threads and whether the BLAS was kept to one thread,
``core/threads.py``), and the total and the field queries for references of
10 up to 1,000 objects (median and fastest of ``--repeats`` fresh estimators
each). A hand-crafted field has one backend, numpy. Then, with the numpy
backend and the default preset: cold, cached-on-disk (new process) and warm
estimates (``cache.py``) and a 100-job manifest with 1 and 2 processes
(``manifest.py``).
``targets`` compares the numbers with the issue's targets; on a shared machine
compare ratios within one run.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from ..errors import BadInput
from ..estimator import Estimator
from ..field.descriptor import torch_available
from ..field.kinds import preset_field
from ..preset import Preset, load_preset
from ..threads import SINGLE_THREADED_BLAS, available_cores
from .cache import cache_times
from .fixture import ROI, fixture
from .manifest import manifest_times
from .metered import MeteredField


def matmul_flops(n: int = 2048, repeats: int = 3) -> float:
    a = np.random.default_rng(0).random((n, n), dtype=np.float32)
    a @ a
    best = min(_timed(lambda: a @ a) for _ in range(repeats))
    return 2 * n ** 3 / best


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def field_report(field: MeteredField, matmul: float) -> dict:
    """What the field did: its queries and seconds, and a network's rate against ``matmul``."""
    out = {"kind": "network" if field.is_network else "handcrafted",
           "queries_evaluated": field.queries, "seconds": round(field.seconds, 3)}
    if not field.is_network:
        return out
    achieved = field.flops / field.seconds
    return {**out, "config": field.field.weights.config.__dict__,
            "bucket_threads": field.field.workers, "single_threaded_blas": SINGLE_THREADED_BLAS.active,
            "mean_tokens": round(field.tokens / max(field.queries, 1), 1),
            "gflop": round(field.flops / 1e9, 3),
            "achieved_gflops": round(achieved / 1e9, 2),
            "matmul_gflops": round(matmul / 1e9, 2),
            "fraction_of_matmul": round(achieved / matmul, 3),
            "by_call_size": field.by_call_size()}


def run(preset: Preset, backend: str, repeats: int, sizes: list[int]) -> dict:
    field = MeteredField(preset_field(preset, backend))
    target, reference = fixture(30)
    Estimator(preset, field=field).estimate(target, reference, ROI, top_k=5)   # warm-up
    field.reset()
    phases: dict[str, list[float]] = {}
    second: list[float] = []
    for _ in range(repeats):
        est = Estimator(preset, field=field)
        result = est.estimate(target, reference, ROI, top_k=5)
        for k, v in result.timing_s.items():
            phases.setdefault(k, []).append(v)
        t0 = time.perf_counter()
        est.estimate(target, reference, ["Desk", "Chair"], top_k=5)
        second.append(time.perf_counter() - t0)
    scaling, fastest, queries = {}, {}, {}
    for n in sizes:
        t, r = fixture(n)
        totals, counts = [], []
        for _ in range(repeats):
            before = field.queries
            totals.append(Estimator(preset, field=field).estimate(t, r, ROI, top_k=5).timing_s["total"])
            counts.append(field.queries - before)
        scaling[str(n)] = round(statistics.median(totals), 4)
        fastest[str(n)] = round(min(totals), 4)
        queries[str(n)] = int(statistics.median(counts))
    return {
        "preset": preset.name,
        "backend": field.field.backend if field.is_network else "numpy",
        "fixture": {"roi_objects": 3, "keypoints_per_object": preset.keypoints_per_object,
                    "reference_objects": 30, "top_k": 5},
        "status": result.status, "maps": len(result.maps),
        "median_s": {k: round(statistics.median(v), 4) for k, v in phases.items()},
        "second_estimate_same_reference_s": round(statistics.median(second), 4),
        "field": field_report(field, matmul_flops() if field.is_network else 0.0),
        "total_s_by_reference_objects": scaling,
        "fastest_total_s_by_reference_objects": fastest,
        "field_queries_by_reference_objects": queries,
    }


def targets(numpy_run: dict, cache: dict | None) -> dict:
    """The issue's targets against this run's numbers."""
    out = {}
    for kind in ("", "fastest_"):
        total = numpy_run[f"{kind}total_s_by_reference_objects"]
        if "10" in total and "300" in total:
            ratio = total["300"] / total["10"]
            out[f"{kind}t300_over_t10"] = {"value": round(ratio, 2), "target": 2.5, "met": ratio <= 2.5}
        if "1000" in total:
            out[f"{kind}t1000_s"] = {"value": total["1000"], "target": 1.5, "met": total["1000"] <= 1.5}
    fraction = numpy_run["field"].get("fraction_of_matmul")
    if fraction is not None:         # a network field's rate
        out["field_fraction_of_matmul"] = {"value": fraction, "target": 0.3, "met": fraction >= 0.3}
    if cache is not None:
        out["disk_new_process_s"] = {"value": cache["disk_new_process_s"], "target": 0.15,
                                     "met": cache["disk_new_process_s"] <= 0.15}
        out["warm_same_process_s"] = {"value": cache["warm_other_roi_s"], "target": 0.1,
                                      "met": cache["warm_other_roi_s"] <= 0.1}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m core.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default=None, help="preset whose field is timed (default: the bundled one)")
    parser.add_argument("--backend", choices=["numpy", "torch", "both"], default="both",
                        help="a network field's backend (a hand-crafted field has numpy alone)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", default="10,30,100,300,1000")
    parser.add_argument("--manifest-jobs", type=int, default=100, help="0 skips the manifest run")
    parser.add_argument("--cache-repeats", type=int, default=3, help="0 skips the cache runs")
    args = parser.parse_args()
    try:
        preset = load_preset(args.preset)
    except BadInput as exc:
        parser.exit(2, f"error: {exc}\n")
    backends = ["numpy", "torch"] if args.backend == "both" else [args.backend]
    if not torch_available() or preset.field_kind != "network":
        backends = [b for b in backends if b != "torch"] or ["numpy"]
    sizes = [int(s) for s in args.sizes.split(",") if s]
    started = time.perf_counter()
    out: dict = {"machine": {"cores": available_cores(), "load_average_at_start": os.getloadavg()}}
    out.update({b: run(preset, b, args.repeats, sizes) for b in backends})
    cache = cache_times(30, args.cache_repeats) if args.cache_repeats else None
    if cache is not None:
        out["cache"] = cache
    if args.manifest_jobs:
        out["manifest"] = manifest_times(args.manifest_jobs)
    if "numpy" in out:
        out["targets"] = targets(out["numpy"], cache)
    out["machine"]["load_average_at_end"] = os.getloadavg()
    out["machine"]["wall_s"] = round(time.perf_counter() - started, 1)
    print(json.dumps(out, indent=1))
