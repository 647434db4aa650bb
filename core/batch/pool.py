"""Jobs in parallel processes, outcomes in manifest order (docs/formats.md §9).

Each process builds its own worker once (``make_worker``: a picklable
callable, e.g. a frozen dataclass), so what a worker keeps between jobs (the
estimator with its loaded weights and in-memory feature cache) is reused for
every job that process takes. Jobs are handed out one at a time from a shared
queue, so a slow job does not hold up the others. Processes are started with
``spawn``: no state of the caller (threads, Blender) is inherited, and each
sees the BLAS and OpenMP thread counts set to its share of the cores
(``thread_limits``), which the descriptor field's bucket threads also keep to
(``threads.thread_budget``). A worker
turns every problem of its job into a failed ``JobOutcome``; a process that dies
anyway fails the job it held.
"""
from __future__ import annotations

import multiprocessing
import os
from collections import Counter
from contextlib import contextmanager
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any, Callable, Protocol, Sequence, TypeVar

from ..threads import THREAD_VARIABLES, available_cores


class HasId(Protocol):
    @property
    def id(self) -> str: ...


J = TypeVar("J", bound=HasId)

DONE, UNMAPPABLE, SKIPPED, FAILED = "done", "unmappable", "skipped", "failed"


@dataclass(frozen=True)
class JobOutcome:
    """How one job ended: ``status`` DONE, UNMAPPABLE (no map, transfers skipped), SKIPPED
    (done by an earlier run) or FAILED (``message`` says why)."""

    id: str
    status: str
    seconds: float = 0.0
    message: str = ""


Worker = Callable[[J], JobOutcome]

REPORT_FORMAT = "scene-analogy.manifest-report/1"


def outcome_line(outcome: JobOutcome) -> str:
    """One line of a batch's stdout: status, job, seconds, note."""
    note = f": {outcome.message}" if outcome.message else ""
    return f"{outcome.status:<10} {outcome.id} ({outcome.seconds:.1f} s){note}"


def manifest_report(manifest: str, shard: str, processes: int, outcomes: Sequence[JobOutcome],
                    wall_s: float) -> dict[str, Any]:
    """The ``scene-analogy.manifest-report/1`` summary of a run (docs/formats.md §9)."""
    return {"format": REPORT_FORMAT, "manifest": manifest, "shard": shard, "processes": processes,
            "counts": dict(Counter(o.status for o in outcomes)), "wall_s": round(wall_s, 3),
            "jobs": [{"id": o.id, "status": o.status, "seconds": round(o.seconds, 3),
                      "message": o.message} for o in outcomes]}


def run_in_threads(jobs: Sequence[J], worker: Worker, threads: int,
                   report: Callable[[JobOutcome], None] = lambda outcome: None) -> list[JobOutcome]:
    """Run jobs whose worker starts a process of its own (a Blender per job): from ``threads``
    threads, which only wait; outcomes in the order of ``jobs``."""
    def run(job: J) -> JobOutcome:
        outcome = worker(job)
        report(outcome)
        return outcome

    with ThreadPoolExecutor(max(1, threads)) as pool:
        return list(pool.map(run, jobs))


def threads_per_process(processes: int) -> int:
    """Threads each of ``processes`` worker processes may use: the cores shared out, at least one."""
    return max(1, available_cores() // max(1, processes))


@contextmanager
def thread_limits(threads: int):
    """Processes started inside see ``THREAD_VARIABLES`` set to ``threads`` (unless the
    caller set them): N processes of a BLAS that spins one thread per core each would
    share the cores N-fold and wait on one another."""
    added = [name for name in THREAD_VARIABLES if name not in os.environ]
    os.environ.update({name: str(threads) for name in added})
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def _serve(make_worker: Callable[[], Worker], tasks, conn) -> None:
    """A worker process: take jobs until the sentinel, say which one it starts and how it ended
    (``Connection.send`` writes at once, so nothing is lost if the process dies later)."""
    worker = make_worker()
    for index, job in iter(tasks.get, None):
        conn.send(("start", index))
        try:
            outcome = worker(job)
        except BaseException as exc:       # a worker should not raise; keep the batch going
            outcome = JobOutcome(job.id, FAILED, 0.0, f"internal error: {exc.__class__.__name__}: {exc}")
        conn.send(("end", index, outcome))
    conn.close()


def run_jobs(jobs: Sequence[J], make_worker: Callable[[], Worker], processes: int,
             report: Callable[[JobOutcome], None] = lambda outcome: None) -> list[JobOutcome]:
    """Run every job (in ``processes`` processes; 1: in this one); ``report`` sees each outcome
    as it arrives; returns the outcomes in the order of ``jobs``."""
    if processes <= 1 or len(jobs) <= 1:
        worker = make_worker()
        outcomes = []
        for job in jobs:
            outcomes.append(worker(job))
            report(outcomes[-1])
        return outcomes
    ctx = multiprocessing.get_context("spawn")
    tasks = ctx.Queue()
    for item in enumerate(jobs):
        tasks.put(item)
    count = min(processes, len(jobs))
    for _ in range(count):
        tasks.put(None)
    got: dict[int, JobOutcome] = {}

    def lost(index: int) -> None:
        got[index] = JobOutcome(jobs[index].id, FAILED, 0.0, "its worker process ended unexpectedly")
        report(got[index])

    procs, holding = [], {}
    try:
        with thread_limits(threads_per_process(count)):
            for _ in range(count):
                reader, writer = ctx.Pipe(duplex=False)
                procs.append(ctx.Process(target=_serve, args=(make_worker, tasks, writer), daemon=True))
                procs[-1].start()
                writer.close()
                holding[reader] = None
        while holding and len(got) < len(jobs):
            for reader in wait(list(holding)):
                try:
                    message = reader.recv()
                except EOFError:                      # the process ended
                    held = holding.pop(reader)
                    if held is not None:
                        lost(held)
                    continue
                if message[0] == "start":
                    holding[reader] = message[1]
                else:
                    got[message[1]] = message[2]
                    holding[reader] = None
                    report(message[2])
    finally:
        for p in procs:
            p.join(timeout=5 if len(got) == len(jobs) else 0)
            if p.is_alive():
                p.terminate()
    for index in range(len(jobs)):
        if index not in got:
            lost(index)
    return [got[i] for i in range(len(jobs))]
