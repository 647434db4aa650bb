"""One job of a manifest on scene files: is it done, and doing it (docs/formats.md §9).

A job reads its scenes, estimates the maps (paper §3.3) and, when a map was
found, does its transfers (§4.2) with the map each names; every output is
computed before the first is written, so a job that fails on bad input writes
nothing. It is done when its result file is current (``outputs_current``) and
either its transfer outputs are current too or the result is unmappable
(there is nothing to transfer).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import BadInput
from ..estimator import Estimator, estimate_to_json
from ..field.feature_cache import DEFAULT_LIMIT_BYTES, FeatureCache
from ..jsonio import read_json, write_json_atomic
from ..mapping.scenemap import SceneMap
from ..preset import load_preset
from ..scene.scene import Scene, read_scene
from ..transfer.placement import place_objects, placements_to_json, props_from_json
from ..transfer.trajectory import (
    Agent,
    Region,
    agent_path_from_json,
    path_to_json,
    transfer_path,
)
from .manifest import Job, ObjectTransfer, Transfer, outputs_current
from .pool import DONE, FAILED, UNMAPPABLE, JobOutcome


def job_done(job: Job) -> bool:
    """Whether an earlier run finished this job and no input changed since."""
    if not outputs_current(job.inputs, (job.out,)):
        return False
    if outputs_current(job.inputs, job.outputs):
        return True
    try:
        result = read_json(job.out)
    except BadInput:
        return False
    return isinstance(result, dict) and result.get("status") == "unmappable"


def _chosen_map(maps: list[SceneMap], transfer: Transfer, where: str) -> SceneMap:
    if transfer.map_index >= len(maps):
        raise BadInput(f"{where}: map_index {transfer.map_index} is out of range (the estimate "
                       f"found {len(maps)} map{'s' if len(maps) != 1 else ''})")
    return maps[transfer.map_index]


def transfer_json(job: Job, transfer: Transfer, maps: list[SceneMap], target: Scene,
                  reference: Scene) -> dict[str, Any]:
    """The placement file (§5) or path file (§6) of one transfer."""
    scene_map = _chosen_map(maps, transfer, f"job '{job.id}'")
    if isinstance(transfer, ObjectTransfer):
        props = props_from_json(read_json(transfer.objects), str(transfer.objects))
        return placements_to_json(place_objects(scene_map, reference, props, target))
    path = agent_path_from_json(read_json(transfer.path), str(transfer.path))
    region = Region(str(job.out), scene_map.roi_points, (scene_map,))
    return path_to_json(transfer_path(path, reference, [region], mode=transfer.mode,
                                      agent=Agent(radius=transfer.agent_radius),
                                      require_near=False, seed=job.seed))


@dataclass
class SceneJobWorker:
    """Does scene jobs; keeps one estimator per preset (weights and features in memory)."""

    cache: FeatureCache | None = None
    backend: str = "numpy"                  # the descriptor field's (``DescriptorField``)
    estimators: dict[str | None, Estimator] = field(default_factory=dict)

    def estimator(self, preset: str | None) -> Estimator:
        if preset not in self.estimators:
            self.estimators[preset] = Estimator(load_preset(preset), backend=self.backend,
                                                feature_cache=self.cache)
        return self.estimators[preset]

    def __call__(self, job: Job) -> JobOutcome:
        start = time.perf_counter()
        try:
            status = self.run(job)
        except BadInput as exc:
            return JobOutcome(job.id, FAILED, time.perf_counter() - start, str(exc))
        except Exception as exc:  # one job's bug must not stop the batch
            return JobOutcome(job.id, FAILED, time.perf_counter() - start,
                           f"internal error: {exc.__class__.__name__}: {exc}")
        note = "" if status == DONE else "no map found" + (": transfers skipped" if job.transfers else "")
        return JobOutcome(job.id, status, time.perf_counter() - start, note)

    def run(self, job: Job) -> str:
        target, reference = read_scene(job.target), read_scene(job.reference)
        estimator = self.estimator(job.preset)
        est = estimator.estimate(target, reference, list(job.roi), top_k=job.top_k, seed=job.seed,
                                 places=job.places)
        outputs = [(job.out, estimate_to_json(est, str(job.target), str(job.reference),
                                              seed=job.seed, preset=estimator.preset.name))]
        if est.status == "mapped":
            outputs += [(t.out, transfer_json(job, t, est.maps, target, reference))
                        for t in job.transfers]
        for path, data in outputs:
            write_json_atomic(path, data)
        return DONE if est.status == "mapped" else UNMAPPABLE


@dataclass(frozen=True)
class SceneJobWorkers:
    """Makes a ``SceneJobWorker`` in each process (picklable: a folder, not a cache object)."""

    cache_dir: Path | None = None
    cache_limit_bytes: int = DEFAULT_LIMIT_BYTES
    backend: str = "numpy"

    def __call__(self) -> SceneJobWorker:
        cache = None if self.cache_dir is None else FeatureCache(self.cache_dir, self.cache_limit_bytes)
        return SceneJobWorker(cache, self.backend)
