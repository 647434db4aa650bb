"""The estimator: scenes in, scene analogies out (paper §3, the whole pipeline).

``Estimator`` holds a preset and its descriptor field, computes the target
features at the RoI keypoints and the reference features at the reference
keypoints, and runs the coarse-to-fine map estimation of ``mapping/``.
Keypoint features (``field.keypoint_features``) are computed where the map
estimation reads them: around the candidates that could host the region.
They are kept per scene, keyed by the scene's keypoints and the field
(``field.feature_cache.feature_key``): in memory for the estimator's life (a
second region mapped into the same room, what the Blender panel does when the
user tries another selection, skips the expensive part) and, given a
``FeatureCache``, on disk for other processes and sessions, beside the
scene's keypoints.
"""
from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from .errors import BadInput
from .field.feature_cache import FeatureCache, feature_key
from .field.kinds import preset_field
from .field.keypoint_features import KeypointFeatures
from .jsonio import read_json
from .mapping.coarse_to_fine import (
    EstimatedMaps,
    InterpolatedField,
    MapProblem,
    PhaseTimes,
    estimate_maps,
)
from .mapping.scenemap import SceneMap, scene_map_from_json
from .options import SEED, TOP_K
from .preset import Preset
from .scene.keypoints import KeypointScene, build_keypoint_scene, keypoint_key
from .scene.scene import Scene, resolve_ids, scene_fingerprint

RESULT_FORMAT = "scene-analogy.result/1"


class Cancelled(Exception):
    """Raised inside ``Estimator.estimate`` when the caller's cancel() returned True."""


class Field(Protocol):
    """Anything that describes query points in a keypoint scene (learned or hand-crafted)."""

    @property
    def dim(self) -> int: ...

    @property
    def fingerprint(self) -> str: ...     # what its values depend on (a hex digest)

    def describe(self, kp: KeypointScene, queries: np.ndarray) -> np.ndarray: ...


@dataclass
class Estimate:
    """The outcome of one estimation (docs/formats.md §2 result file, in memory)."""

    status: str                               # "mapped" | "unmappable"
    maps: list[SceneMap]
    roi: list[str]
    warnings: list[str] = field(default_factory=list)
    timing_s: dict[str, float] = field(default_factory=dict)


class Estimator:
    """Neural contextual scene maps with one preset; reusable across many estimates.

    The field is the preset's (``field.kinds``) unless one is given; ``backend``
    is a network field's. ``cache_size`` scenes keep their keypoint features in
    memory (and twice as many their keypoints); with ``feature_cache`` the
    features are also read from and written to disk.
    """

    def __init__(self, preset: Preset, field: Field | None = None, backend: str = "numpy",
                 cache_size: int = 4, feature_cache: FeatureCache | None = None) -> None:
        self.preset = preset
        self.field: Field = field if field is not None else preset_field(preset, backend)
        self.feature_cache = feature_cache
        self._cache: OrderedDict[str, KeypointFeatures] = OrderedDict()
        self._cache_size = cache_size
        self._stored: dict[str, int] = {}      # rows on disk per key, as far as we know
        self._keypoints: OrderedDict[str, tuple[KeypointScene, list[str]]] = OrderedDict()

    def keypoint_scene(self, scene: Scene) -> tuple[KeypointScene, list[str]]:
        """The scene's keypoints and label warnings; kept for the last few scenes, and with
        a ``feature_cache`` on disk beside the features."""
        key = scene_fingerprint(scene)
        if key not in self._keypoints:
            self._keypoints[key] = self._sampled(scene, key)
            while len(self._keypoints) > 2 * self._cache_size:
                self._keypoints.popitem(last=False)
        self._keypoints.move_to_end(key)
        kp, warnings = self._keypoints[key]
        return kp, list(warnings)

    def _sampled(self, scene: Scene, digest: str) -> tuple[KeypointScene, list[str]]:
        """The scene's keypoints from the disk cache, else sampled (and stored there).

        A folder that cannot be written is reported once the features are stored
        (``_store``), so a failed write here is not reported twice."""
        budget = self.preset.keypoints_per_object
        if self.feature_cache is None:
            return build_keypoint_scene(scene, budget)
        key = keypoint_key(digest, budget)
        stored = self.feature_cache.load_keypoints(key)
        if stored is not None:
            return stored
        sampled = build_keypoint_scene(scene, budget)
        try:
            self.feature_cache.save_keypoints(key, *sampled)
        except OSError:
            pass
        return sampled

    def keypoint_features(self, kp: KeypointScene) -> KeypointFeatures:
        """The field at the scene's keypoints, computed where read; kept per scene."""
        key = feature_key(kp, self.field.fingerprint)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        features = KeypointFeatures.empty(len(kp.points), self.field.dim,
                                          lambda index: self.field.describe(kp, kp.points[index]))
        if self.feature_cache is not None:
            stored = self.feature_cache.load(key, len(kp.points), self.field.dim)
            if stored is not None:
                features.absorb(*stored)
            self._stored[key] = int(features.known.sum())
        self._cache[key] = features
        while len(self._cache) > self._cache_size:
            self._stored.pop(self._cache.popitem(last=False)[0], None)
        return features

    def _store(self, kp: KeypointScene, features: KeypointFeatures) -> list[str]:
        """Write the scene's features to disk when rows were added; returns warnings."""
        key = feature_key(kp, self.field.fingerprint)
        known = int(features.known.sum())
        if self.feature_cache is None or known <= self._stored.get(key, 0):
            return []
        try:
            self.feature_cache.save(key, len(kp.points), *features.rows())
        except OSError as exc:
            return [f"feature cache not written to {self.feature_cache.folder}: "
                    f"{exc.strerror or exc}"]
        self._stored[key] = known
        return []

    def estimate(self, target: Scene, reference: Scene, roi_ids: Sequence[str], top_k: int = 1,
                 seed: int = 0, progress: Callable[[float, str], None] | None = None,
                 cancel: Callable[[], bool] | None = None, places: bool = False) -> Estimate:
        """Map the RoI objects of ``target`` into ``reference``; top-K distinct maps, best first.

        With ``places``, the maps are every analogous place of the region (up to
        K): no reference object is claimed by two of them (``mapping.places``).
        The pipeline is deterministic; ``seed`` is recorded for reproducibility and
        reserved for randomised variants.
        """
        TOP_K.check(top_k)
        SEED.check(seed)
        roi_ids = resolve_ids(target, list(roi_ids), target.name or "target")
        report = progress or (lambda fraction, phase: None)

        def check() -> None:
            if cancel is not None and cancel():
                raise Cancelled()

        start = time.perf_counter()
        report(0.0, "keypoints")
        kt, warn_t = self.keypoint_scene(target)
        kr, warn_r = self.keypoint_scene(reference)
        warnings = list(dict.fromkeys(warn_t + warn_r))
        if not reference.objects:
            warnings.append("the reference scene has no objects")
        check()
        report(0.05, "descriptor fields")
        roi = [kt.index_of(i) for i in roi_ids]
        roi_index, roi_owner = kt.roi_rows(roi)
        target_features = self.keypoint_features(kt)
        reference_features = self.keypoint_features(kr)
        spent = target_features.seconds + reference_features.seconds
        roi_features = target_features.take(roi_index)
        check()
        estimated = EstimatedMaps([], PhaseTimes())
        shared = {kt.labels[i] for i in roi} & set(kr.labels)
        if shared:
            ref_field = InterpolatedField.over(kr, reference_features, self.preset.idw_neighbours,
                                               self.preset.idw_softening)
            report(0.3, "affine maps")
            problem = MapProblem(kt, kr, roi, kt.points[roi_index], roi_owner, roi_features, ref_field,
                                 target_features)
            estimated = estimate_maps(problem, self.preset, top_k, report, check, places)
        else:
            warnings.append("the reference has no object with a label of the region of interest")
        features = target_features.seconds + reference_features.seconds - spent
        warnings += self._store(kt, target_features) + self._store(kr, reference_features)
        timing = {"features": features, **asdict(estimated.times), "total": time.perf_counter() - start}
        report(1.0, "done")
        return Estimate("mapped" if estimated.maps else "unmappable", estimated.maps, roi_ids, warnings,
                        {k: round(v, 4) for k, v in timing.items()})


# ----------------------------------------------------------------------------------------
# result files (docs/formats.md §2)
# ----------------------------------------------------------------------------------------

def estimate_to_json(est: Estimate, target: str, reference: str, seed: int = 0,
                     preset: str = "") -> dict[str, Any]:
    return {"format": RESULT_FORMAT, "status": est.status, "target": target,
            "reference": reference, "roi": list(est.roi), "seed": seed, "preset": preset,
            "maps": [m.to_json() for m in est.maps], "warnings": list(est.warnings),
            "timing_s": dict(est.timing_s)}


def read_result_maps(path: str) -> tuple[dict[str, Any], list[SceneMap]]:
    """Read a result file; returns its JSON and its maps (empty when unmappable)."""
    data = read_json(path)
    if not isinstance(data, dict) or data.get("format") != RESULT_FORMAT:
        raise BadInput(f"{path}: not a '{RESULT_FORMAT}' result file")
    raw = data.get("maps")
    if not isinstance(raw, list):
        raise BadInput(f"{path}: 'maps' is missing or not a list")
    maps = [scene_map_from_json(m, f"{path}: maps[{i}]") for i, m in enumerate(raw)]
    return data, maps


def select_map(path: str, index: int) -> SceneMap:
    """One map of a result file; an unmappable result or a bad index is a ``BadInput``."""
    data, maps = read_result_maps(path)
    if data.get("status") == "unmappable" or not maps:
        raise BadInput(f"{path}: status is 'unmappable': there is no map to apply")
    if not 0 <= index < len(maps):
        raise BadInput(f"{path}: --map-index {index} is out of range (the result has "
                       f"{len(maps)} map{'s' if len(maps) != 1 else ''})")
    return maps[index]
