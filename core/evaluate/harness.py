"""Scoring one method on one pair, every method alike (paper §4.1, supplement C.4).

A method is anything with ``estimate(target, reference, roi_ids, top_k, seed)``
returning the estimator's ``Estimate`` (status + maps with ``apply``): our
estimator with any field or preset, and the baselines. The harness evaluates
the best map at the pair's evaluation points and composes the metrics of
``metrics.py``:

* PCP and symmetry-lenient PCP on pairs with point ground truth, over the RoI
  objects that have a counterpart; a missing map scores 0.
* Bijectivity PCP on mappable pairs: the inverse map is estimated by the same
  method with the scenes swapped, its RoI being the reference objects of the
  ground-truth group match; missing maps either way score 0. Beside it, the
  lenient bijectivity PCP counts a round trip onto the same place of an
  identical instance of the object, under any symmetry of its box
  (``pairs.round_trip_alternatives``), each object scored against its best one.
* Chamfer accuracy on every pair (unmappable pairs by status).

Beside the methods, ``placement_reference`` scores a yardstick on the pairs
with point ground truth: every point sent to the same place of its
ground-truth counterpart's canonical box frame (``pairs.canonical_placement``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from ..estimator import Estimate
from ..scene.labels import normalise_label
from ..scene.scene import Scene
from .metrics import (
    ReferenceObject,
    bijectivity_pcp,
    chamfer_accuracy,
    pcp,
    semantic_chamfer,
    symmetric_pcp,
)
from .pairs import ScenePair, canonical_placement

PCP_ALPHAS = (0.25, 0.5)
CHAMFER_ALPHAS = (0.15, 0.20)


class Method(Protocol):
    def estimate(self, target: Scene, reference: Scene, roi_ids: Sequence[str], top_k: int = 1,
                 seed: int = 0) -> Estimate: ...


@dataclass(frozen=True)
class NamedMethod:
    """A row of the table: a display name and the thing that estimates maps."""

    name: str
    method: Method
    note: str = ""


@dataclass(frozen=True)
class PairScore:
    """Everything measured for one (method, pair)."""

    method: str
    pair: str
    family: str
    tag: str
    mappable: bool
    status: str
    cost: float | None               # cost of the best map (None: no map)
    time_s: float
    reference_objects: int
    pcp: dict[float, float] | None
    pcp_symmetric: dict[float, float] | None
    bi_pcp: dict[float, float] | None
    chamfer: float | None            # mean semantic Chamfer distance; inf: label mismatch
    chamfer_accuracy: dict[float, float]
    matches: dict[str, str | None]
    mapped_points: np.ndarray | None  # F(eval points), for figures
    bi_pcp_lenient: dict[float, float] | None = None   # round trips onto identical instances too

    def to_json(self) -> dict[str, Any]:
        def keyed(d: dict[float, float] | None) -> dict[str, float] | None:
            return None if d is None else {f"{k:g}": round(v, 4) for k, v in d.items()}

        finite = self.chamfer is not None and math.isfinite(self.chamfer)
        return {"method": self.method, "pair": self.pair, "family": self.family, "tag": self.tag,
                "mappable": self.mappable, "status": self.status,
                "cost": None if self.cost is None else round(self.cost, 4),
                "time_s": round(self.time_s, 4), "reference_objects": self.reference_objects,
                "pcp": keyed(self.pcp), "pcp_symmetric": keyed(self.pcp_symmetric),
                "bi_pcp": keyed(self.bi_pcp), "bi_pcp_lenient": keyed(self.bi_pcp_lenient),
                "chamfer": round(self.chamfer, 4) if finite else None,
                "label_mismatch": self.chamfer is not None and not finite,
                "chamfer_accuracy": keyed(self.chamfer_accuracy), "matches": self.matches}


@dataclass(frozen=True)
class ReferenceScore:
    """PCP of the canonical placement on one pair: what a perfect object-level map scores."""

    pair: str
    family: str
    tag: str
    pcp: dict[float, float]
    pcp_symmetric: dict[float, float]

    def to_json(self) -> dict[str, Any]:
        return {"pair": self.pair, "family": self.family, "tag": self.tag,
                "pcp": {f"{k:g}": round(v, 4) for k, v in self.pcp.items()},
                "pcp_symmetric": {f"{k:g}": round(v, 4) for k, v in self.pcp_symmetric.items()}}


def matched_objects(pair: ScenePair) -> tuple[list[int], np.ndarray]:
    """Positions in the RoI of the objects with a ground-truth counterpart, and the
    mask of their evaluation points (the points PCP and Bi-PCP are scored on)."""
    with_match = [k for k, oid in enumerate(pair.roi_ids) if pair.matches.get(oid) is not None]
    return with_match, np.isin(pair.eval_owner, with_match)


def point_scores(pair: ScenePair, rows: np.ndarray, mapped: np.ndarray
                 ) -> tuple[dict[float, float], dict[float, float]]:
    """PCP and symmetry-lenient PCP of ``mapped``, the images of the evaluation points ``rows``."""
    gt = pair.ground_truth[:, rows]
    return ({a: pcp(mapped, gt[0], a) for a in PCP_ALPHAS},
            {a: symmetric_pcp(mapped, gt, pair.eval_owner[rows], a) for a in PCP_ALPHAS})


def placement_reference(pair: ScenePair) -> ReferenceScore | None:
    """The canonical placement scored like a method's map; None without point ground truth."""
    _, rows = matched_objects(pair)
    if pair.ground_truth is None or not rows.any():
        return None
    placed = canonical_placement(pair.target, pair.roi_ids, pair.reference, pair.matches,
                                 pair.eval_points, pair.eval_owner)
    return ReferenceScore(pair.name, pair.family, pair.tag, *point_scores(pair, rows, placed[rows]))


def _best_map_points(est: Estimate, points: np.ndarray) -> np.ndarray | None:
    if est.status != "mapped" or not est.maps:
        return None
    return est.maps[0].apply(points)


def reference_objects(scene: Scene) -> list[ReferenceObject]:
    return [ReferenceObject(normalise_label(o.label), o.points) for o in scene.objects]


def score_pair(named: NamedMethod, pair: ScenePair, seed: int = 0,
               bijectivity: bool = True) -> PairScore:
    """Run ``named`` on ``pair`` (and on the swapped pair for Bi-PCP) and score it."""
    started = time.perf_counter()
    est = named.method.estimate(pair.target, pair.reference, list(pair.roi_ids), top_k=1,
                                seed=seed)
    elapsed = time.perf_counter() - started
    mapped = _best_map_points(est, pair.eval_points)
    with_match, rows = matched_objects(pair)

    pcp_scores = sym_scores = None
    if pair.ground_truth is not None and rows.any():
        if mapped is None:
            pcp_scores = {a: 0.0 for a in PCP_ALPHAS}
            sym_scores = dict(pcp_scores)
        else:
            pcp_scores, sym_scores = point_scores(pair, rows, mapped[rows])

    bi_scores = bi_lenient = None
    trips = pair.round_trip_alternatives
    if bijectivity and pair.mappable:
        bi_scores = {a: 0.0 for a in PCP_ALPHAS}
        bi_lenient = None if trips is None else dict(bi_scores)
        if mapped is not None:
            inverse_roi = [pair.matches[pair.roi_ids[k]] for k in with_match]
            inv = named.method.estimate(pair.reference, pair.target, inverse_roi, top_k=1,
                                        seed=seed)
            round_trip = _best_map_points(inv, mapped[rows])
            if round_trip is not None:
                bi_scores = {a: bijectivity_pcp(round_trip, pair.eval_points[rows], a)
                             for a in PCP_ALPHAS}
                if trips is not None:
                    bi_lenient = {a: symmetric_pcp(round_trip, trips[:, rows], pair.eval_owner[rows], a)
                                  for a in PCP_ALPHAS}

    chamfer = None
    if mapped is not None and pair.mappable:
        labels = [normalise_label(pair.target.get(pair.roi_ids[k]).label) for k in with_match]
        chamfer = semantic_chamfer([mapped[pair.eval_owner == k] for k in with_match], labels,
                                   reference_objects(pair.reference))
    accuracy = {a: chamfer_accuracy(chamfer, pair.mappable, mapped is not None, a)
                for a in CHAMFER_ALPHAS}
    matches = dict(est.maps[0].matches) if mapped is not None else {}
    cost = float(est.maps[0].cost) if mapped is not None else None
    return PairScore(named.name, pair.name, pair.family, pair.tag, pair.mappable, est.status,
                     cost, elapsed, len(pair.reference.objects), pcp_scores, sym_scores, bi_scores,
                     chamfer, accuracy, matches, mapped, bi_lenient)
