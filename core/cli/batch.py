"""``python -m core batch``: the jobs of a manifest, in parallel processes (docs/formats.md §9).

    python -m core batch --manifest jobs.json [--jobs 2] [--shard 1/4] [--cache-dir DIR] [--field-backend torch] [--report R.json]

Jobs already done by an earlier run are skipped (``scene_job.job_done``), so
an interrupted batch resumes where it stopped. One line per job on stdout as
it ends; failed jobs also on stderr. Exit 0 when every job of the shard ended
done, unmappable or skipped; 4 when one or more failed (the others' outputs
are written); 2 for a bad manifest or bad arguments (nothing runs).
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

from .. import BadInput, write_json_atomic
from ..batch.manifest import Shard, read_manifest
from ..batch.pool import (
    FAILED,
    SKIPPED,
    JobOutcome,
    manifest_report,
    outcome_line,
    run_jobs,
)
from ..batch.scene_job import SceneJobWorkers, job_done
from .estimator_options import add_estimator_arguments, feature_cache, field_backend

EXIT_JOBS_FAILED = 4


def print_outcome(outcome: JobOutcome) -> None:
    """The job's line on stdout; a failed job's also on stderr."""
    print(outcome_line(outcome), flush=True)
    if outcome.status == FAILED:
        print(f"error: job '{outcome.id}': {outcome.message}", file=sys.stderr, flush=True)


def cmd_batch(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    if args.jobs < 1:
        raise BadInput(f"--jobs must be at least 1, got {args.jobs}")
    shard = Shard.parse(args.shard)
    manifest = read_manifest(args.manifest)
    cache = feature_cache(args)
    backend = field_backend(args)
    report_path = Path(args.report) if args.report else None
    if report_path is not None and not report_path.parent.is_dir():
        raise BadInput(f"--report: output folder '{report_path.parent}' does not exist")
    jobs = shard.select(manifest.jobs)
    skipped = {j.id: JobOutcome(j.id, SKIPPED, 0.0, "done by an earlier run") for j in jobs if job_done(j)}
    for outcome in skipped.values():
        print_outcome(outcome)
    todo = [j for j in jobs if j.id not in skipped]
    workers = SceneJobWorkers(None if cache is None else cache.folder,
                              cache.limit_bytes if cache is not None else 0, backend)
    ran = {o.id: o for o in run_jobs(todo, workers, args.jobs, print_outcome)}
    outcomes = [skipped.get(j.id) or ran[j.id] for j in jobs]
    counts = Counter(o.status for o in outcomes)
    wall = time.perf_counter() - start
    print(f"{len(jobs)} job(s) of shard {shard}: " +
          ", ".join(f"{n} {status}" for status, n in sorted(counts.items())) + f" in {wall:.1f} s")
    if report_path is not None:
        write_json_atomic(report_path, manifest_report(str(manifest.path), str(shard), args.jobs,
                                                       outcomes, wall))
    return EXIT_JOBS_FAILED if counts[FAILED] else 0


def add_batch_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("batch", help="run the jobs of a manifest (docs/formats.md §9)")
    p.add_argument("--manifest", required=True)
    p.add_argument("--jobs", type=int, default=1, help="parallel processes (default 1)")
    p.add_argument("--shard", default="1/1", help="K/N: run every N-th job starting at the K-th")
    p.add_argument("--report", default=None, help="JSON summary of every job of the shard")
    add_estimator_arguments(p)
    p.set_defaults(func=cmd_batch)
