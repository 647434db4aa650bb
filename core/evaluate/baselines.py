"""Baselines of paper §4 ("Baselines") and supplement C.1, run through the same harness.

Two object-level baselines that need no descriptor field. Both return the
estimator's result type (``Estimate``: status + ``SceneMap`` list), so the
harness scores every method alike.

* ``RigidLabelMatcher`` — the strongest simple idea: a single similarity
  transform (yaw, uniform scale, translation; mirrors allowed) that puts every
  RoI object on a reference object of the same label. Hypotheses: every
  reference candidate of the RoI's most distinctive label x the 8 yaw/mirror
  starts; each is refined by alternating a label-constrained Hungarian
  assignment of centroids (ungated first, then gated) and an Umeyama fit;
  hypotheses are ranked by the mean distance of the RoI keypoints to the
  nearest reference point of the same label. Unmappable when no RoI label
  occurs in the reference or no hypothesis puts more than half of the RoI
  objects on same-label objects (mean distance within ``valid``).
* ``SceneGraphMatcher`` — supplement C.1: rule-based relation graphs
  (support / adjacent / near from the objects' keypoints, after Jia et al.),
  the reference subgraph most similar to the RoI subgraph by the Jaccard
  coefficients of node labels and relation triplets (Wald et al.), Hungarian
  node matching on label + adjacent-edge features, a similarity transform from
  the matched centroids (ties between subgraphs and node matchings broken by
  how well it fits, never by the objects' order), then rigid ICP per matched
  object. The per-object ICP
  alignments become the map's local displacement (a thin-plate spline through
  the RoI keypoints), so the dense map is defined everywhere.

Transforms are planar (yaw about +Z, optional mirror, uniform scale) because
both scenes stand on a floor with +Z up (docs/formats.md conventions).
"""
from __future__ import annotations

import itertools
import time
from collections import Counter
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from ..estimator import Estimate
from ..geometry.polygon import stands_on
from ..geometry.rigid import MIRROR_X, Similarity, fit_similarity, planar_rotation
from ..mapping.scenemap import SceneMap
from ..scene.labels import normalise_label
from ..scene.sampling import farthest_point_sampling
from ..scene.scene import Scene

PROHIBITIVE = 1e6


# ----------------------------------------------------------------------------------------
# objects and planar similarity transforms
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ObjectSummary:
    """An object as the baselines see it: id, vocabulary label, keypoints."""

    id: str
    label: str | None
    points: np.ndarray

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)

    @cached_property
    def tree(self) -> cKDTree:
        """A search tree over the keypoints, built once (every subgraph and node matching
        that matches the object searches it)."""
        return cKDTree(self.points)


def summarise(scene: Scene, ids: list[str] | None = None, budget: int = 50) -> list[ObjectSummary]:
    """Normalised label and ``budget`` farthest-point keypoints of each (listed) object."""
    objs = scene.objects if ids is None else [scene.get(i) for i in ids]
    return [ObjectSummary(o.id, normalise_label(o.label),
                          o.points[farthest_point_sampling(o.points, budget)]) for o in objs]


def summarise_pair(target: Scene, reference: Scene, roi_ids: list[str], budget: int
                   ) -> tuple[list[ObjectSummary], list[ObjectSummary]]:
    """The RoI objects of the target and every object of the reference, summarised."""
    return summarise(target, roi_ids, budget), summarise(reference, None, budget)


def as_scene_map(sim: Similarity, cost: float, matches: dict[str, str | None],
                 roi_points: np.ndarray, control: np.ndarray | None = None,
                 displacement: np.ndarray | None = None) -> SceneMap:
    """A ``SceneMap`` F(x) = A x + b (+ a TPS through ``control`` when given)."""
    smap = SceneMap(A=sim.A, b=sim.t,
                    control_points=np.zeros((0, 3)) if control is None else control,
                    displacements=np.zeros((0, 3)) if displacement is None else displacement,
                    smoothing=1e-3, cost=float(cost), matches=dict(matches), roi_points=roi_points)
    return replace(smap, mapped_points=smap.apply(roi_points))


def _result(maps: list[SceneMap], roi_ids: list[str], started: float) -> Estimate:
    return Estimate(status="mapped" if maps else "unmappable", maps=maps, roi=list(roi_ids),
                    timing_s={"total": time.perf_counter() - started})


def label_assignment(src: list[ObjectSummary], src_centroids: np.ndarray,
                     ref: list[ObjectSummary], gate: float) -> list[tuple[int, int]]:
    """Hungarian on centroid distances, different labels prohibitive; pairs within ``gate``."""
    ref_c = np.stack([r.centroid for r in ref])
    cost = np.linalg.norm(src_centroids[:, None] - ref_c[None], axis=2)
    same = np.array([[a.label is not None and a.label == b.label for b in ref] for a in src])
    cost = np.where(same, cost, PROHIBITIVE)
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols) if same[r, c] and cost[r, c] <= gate]


# ----------------------------------------------------------------------------------------
# rigid label matcher
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SameLabelDistance:
    """Distance from points to the nearest reference keypoint of a given label."""

    trees: dict[str, cKDTree]
    cap: float

    @classmethod
    def of(cls, ref: list[ObjectSummary], cap: float) -> "SameLabelDistance":
        by_label: dict[str, list[np.ndarray]] = {}
        for r in ref:
            if r.label is not None:
                by_label.setdefault(r.label, []).append(r.points)
        return cls({k: cKDTree(np.concatenate(v)) for k, v in by_label.items()}, cap)

    def per_object(self, points: list[np.ndarray], labels: list[str | None]) -> np.ndarray:
        """Mean capped distance of each object's points to the nearest same-label point."""
        out = np.full(len(points), self.cap)
        for i, (pts, label) in enumerate(zip(points, labels)):
            if label in self.trees:
                out[i] = float(np.minimum(self.trees[label].query(pts)[0], self.cap).mean())
        return out


@dataclass(frozen=True)
class RigidLabelMatcher:
    """One similarity transform matching RoI objects to same-label reference objects.

    An RoI object is an inlier when its keypoints lie on average within
    ``inlier`` of same-label reference points; a hypothesis is valid when more
    than half the RoI objects are inliers and their mean distance is at most
    ``valid`` (so a group of three or more with one member missing can still
    be mapped, but a single shared object is no analogy).
    Hypotheses are ranked by the mean over all RoI objects.
    """

    name: str = "Rigid label matcher"
    gate: float = 1.0        # m: a centroid pair farther apart after the fit is no match
    inlier: float = 0.5      # m: mean same-label distance of an inlier object
    valid: float = 0.25      # m: mean distance of the inliers above which: unmappable
    iterations: int = 5
    budget: int = 50

    def estimate(self, target: Scene, reference: Scene, roi_ids: list[str], top_k: int = 1,
                 seed: int = 0) -> Estimate:
        started = time.perf_counter()
        roi, ref = summarise_pair(target, reference, roi_ids, self.budget)
        ref_labels = Counter(r.label for r in ref if r.label is not None)
        present = [i for i, o in enumerate(roi) if o.label in ref_labels]
        if not present or not ref:
            return _result([], roi_ids, started)
        anchor = min(present, key=lambda i: (ref_labels[roi[i].label], -len(roi[i].points)))
        scorer = SameLabelDistance.of(ref, cap=1.0)
        labels = [o.label for o in roi]
        roi_c = np.stack([o.centroid for o in roi])
        hypotheses: list[tuple[float, Similarity, np.ndarray]] = []
        for cand in (j for j, r in enumerate(ref) if r.label == roi[anchor].label):
            for k, mirror in itertools.product(range(4), (False, True)):
                start = planar_rotation(k * np.pi / 2) @ (MIRROR_X if mirror else np.eye(2))
                sim = fit_similarity(roi_c[anchor], ref[cand].centroid, mirror, fallback=start)
                pairs: list[tuple[int, int]] = [(anchor, cand)]
                for it in range(self.iterations):
                    # the first assignment is ungated: a start is up to 45 degrees off
                    gate = np.inf if it == 0 else self.gate
                    new_pairs = label_assignment(roi, sim(roi_c), ref, gate) or pairs
                    src = roi_c[[p for p, _ in new_pairs]]
                    dst = np.stack([ref[q].centroid for _, q in new_pairs])
                    sim = fit_similarity(src, dst, mirror, fallback=sim.Q)
                    if new_pairs == pairs:
                        break
                    pairs = new_pairs
                dist = scorer.per_object([sim(o.points) for o in roi], labels)
                hypotheses.append((float(dist.mean()), sim, dist))
        hypotheses.sort(key=lambda h: h[0])
        maps: list[SceneMap] = []
        seen: set[tuple[tuple[int, int], ...]] = set()
        all_roi_points = np.concatenate([o.points for o in roi])
        for _, sim, dist in hypotheses:
            if len(maps) >= top_k:
                break
            inliers = dist <= self.inlier
            if 2 * inliers.sum() <= len(roi) or dist[inliers].mean() > self.valid:
                continue
            final = tuple(p for p in label_assignment(roi, sim(roi_c), ref, self.gate)
                          if inliers[p[0]])
            if final in seen:
                continue
            seen.add(final)
            matched = dict(final)
            matches = {o.id: (ref[matched[i]].id if i in matched else None)
                       for i, o in enumerate(roi)}
            maps.append(as_scene_map(sim, float(dist[inliers].mean()), matches, all_roi_points))
        return _result(maps, roi_ids, started)


# ----------------------------------------------------------------------------------------
# scene graph matching
# ----------------------------------------------------------------------------------------

RELATIONS = ("supported by", "supports", "adjacent", "near")


@dataclass(frozen=True)
class SceneGraph:
    """Nodes = objects; ``edges[(i, j)]`` = relation of i to j (both directions stored)."""

    nodes: list[ObjectSummary]
    edges: dict[tuple[int, int], str]

    @cached_property
    def adjacency(self) -> dict[int, set[int]]:
        out: dict[int, set[int]] = {i: set() for i in range(len(self.nodes))}
        for a, b in self.edges:
            out[a].add(b)
        return out

    def node_feature(self, i: int, subset: tuple[int, ...]) -> np.ndarray:
        """Normalised histogram of the relation types of i's edges within ``subset``."""
        counts = Counter(self.edges[(i, j)] for j in self.adjacency[i] & set(subset))
        hist = np.array([counts[r] for r in RELATIONS], float)
        return hist / max(hist.sum(), 1.0)

    def triplets(self, subset: tuple[int, ...]) -> Counter:
        return Counter((self.nodes[a].label, self.edges[(a, b)], self.nodes[b].label)
                       for a, b in itertools.permutations(subset, 2) if (a, b) in self.edges)


def relation_graph(objects: list[ObjectSummary], adjacent: float = 0.25, near: float = 1.0,
                   contact: float = 0.1) -> SceneGraph:
    """Rule-based relations from keypoint gaps and heights (after SceneVerse, Jia et al. 2024)."""
    trees = [cKDTree(o.points) for o in objects]
    centres = [o.centroid for o in objects]
    radii = [float(np.max(np.linalg.norm(o.points - c, axis=1))) for o, c in zip(objects, centres)]
    edges: dict[tuple[int, int], str] = {}
    for i, j in itertools.combinations(range(len(objects)), 2):
        if np.linalg.norm(centres[i] - centres[j]) - radii[i] - radii[j] >= near:
            continue
        gap = float(trees[j].query(objects[i].points)[0].min())
        if gap >= near:
            continue
        if gap <= contact and stands_on(objects[i].points, objects[j].points, contact):
            edges[(i, j)], edges[(j, i)] = "supported by", "supports"
        elif gap <= contact and stands_on(objects[j].points, objects[i].points, contact):
            edges[(i, j)], edges[(j, i)] = "supports", "supported by"
        else:
            rel = "adjacent" if gap < adjacent else "near"
            edges[(i, j)] = edges[(j, i)] = rel
    return SceneGraph(objects, edges)


def connected_subsets(graph: SceneGraph, max_size: int, limit: int,
                      nodes: set[int] | None = None) -> list[tuple[int, ...]]:
    """Connected subsets of 1..max_size of ``nodes`` (default: all; at most ``limit``), each once.

    Connectivity is that of the subgraph induced on ``nodes``.
    """
    allowed = set(range(len(graph.nodes))) if nodes is None else set(nodes)
    out: set[tuple[int, ...]] = set()
    frontier = {(i,) for i in allowed}
    while frontier and len(out) < limit:
        out |= frontier
        grown: set[tuple[int, ...]] = set()
        for sub in frontier:
            if len(sub) >= max_size:
                continue
            around = set().union(*(graph.adjacency[i] for i in sub)) & allowed
            for n in around - set(sub):
                grown.add(tuple(sorted(sub + (n,))))
        frontier = grown - out
    return sorted(out)[:limit]


def jaccard(a: Counter, b: Counter) -> float:
    """Multiset Jaccard coefficient |a ∩ b| / |a ∪ b| (1 for two empty sets)."""
    union = sum((a | b).values())
    return 1.0 if union == 0 else sum((a & b).values()) / union


def subgraph_similarity(g1: SceneGraph, s1: tuple[int, ...], g2: SceneGraph,
                        s2: tuple[int, ...]) -> float:
    """Mean of the node-label and relation-triplet Jaccard coefficients (3DSSG, Wald et al.)."""
    nodes1 = Counter(g1.nodes[i].label for i in s1)
    nodes2 = Counter(g2.nodes[i].label for i in s2)
    return 0.5 * (jaccard(nodes1, nodes2) + jaccard(g1.triplets(s1), g2.triplets(s2)))


def _shape_gap(roi: list[ObjectSummary], ref: list[ObjectSummary], pairs: list[tuple[int, int]],
               sim: Similarity) -> float:
    """Mean distance of the matched RoI objects' points, moved by ``sim``, to their matches'."""
    return float(np.mean([ref[j].tree.query(sim(roi[i].points))[0].mean() for i, j in pairs]))


def equal_cost_assignments(cost: np.ndarray, max_rows: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Every assignment of rows to columns of ``cost`` (R, C) as cheap as the optimal one.

    ``linear_sum_assignment`` returns one optimum, chosen by index order; with at
    most ``max_rows`` rows and columns every injective assignment is enumerated
    (at most 5! = 120) and all optima are returned, in a fixed order. Larger
    problems get the one optimum.
    """
    r, c = cost.shape
    if r > c:                  # more rows than columns: assign the columns, then swap back
        return [(rows, cols) for cols, rows in equal_cost_assignments(cost.T, max_rows)]
    rows, cols = linear_sum_assignment(cost)
    if c > max_rows:
        return [(rows, cols)]
    optimum = float(cost[rows, cols].sum())
    out = []
    for perm in itertools.permutations(range(c), r):
        if float(cost[rows, perm].sum()) <= optimum + 1e-9 * max(1.0, abs(optimum)):
            out.append((rows, np.array(perm)))
    return out


def rigid_icp(src: np.ndarray, dst: np.ndarray, iterations: int = 20) -> Similarity:
    """Point-to-point ICP with a proper yaw-only rigid transform (objects stay upright)."""
    tree = cKDTree(dst)
    total = Similarity(np.eye(2), 1.0, np.zeros(3))
    moved = src
    for _ in range(iterations):
        nearest = dst[tree.query(moved)[1]]
        step = fit_similarity(moved, nearest, mirror=False, scale_range=(1.0, 1.0))
        moved = step(moved)
        total = Similarity(step.Q @ total.Q, 1.0, step(total.t[None])[0])
        if np.linalg.norm(step.t) < 1e-5 and abs(step.Q[1, 0]) < 1e-6:
            break
    return total


@dataclass(frozen=True)
class SceneGraphMatcher:
    """Scene graph matching followed by a centroid similarity fit and per-object ICP.

    Subgraphs are ranked by their similarity; equally similar ones (frequent:
    the Jaccard coefficients take few values) by how many objects they match,
    then by how close their similarity carries the RoI objects' points to their
    matches', so that the result does not depend on the order of the objects
    in the scene (it did: group-level Bi-PCP@0.25 0.80 in the pairs' order,
    0.65-0.72 with the objects shuffled).
    """

    name: str = "Scene graph matching"
    min_similarity: float = 0.5   # below this best subgraph similarity: unmappable
    subset_limit: int = 20000
    budget: int = 50
    max_enumerated: int = 5      # RoIs up to this size: every equal-cost node matching is tried

    def estimate(self, target: Scene, reference: Scene, roi_ids: list[str], top_k: int = 1,
                 seed: int = 0) -> Estimate:
        started = time.perf_counter()
        roi, ref = summarise_pair(target, reference, roi_ids, self.budget)
        if not ref:
            return _result([], roi_ids, started)
        g_roi = relation_graph(roi)
        g_ref = relation_graph(ref)
        whole = tuple(range(len(roi)))
        # A node whose label the RoI lacks only lowers both Jaccard coefficients, so the
        # subgraphs worth listing are those over reference nodes of the RoI's labels.
        roi_labels = {o.label for o in roi}
        nodes = {i for i, r in enumerate(ref) if r.label in roi_labels}
        candidates = connected_subsets(g_ref, len(roi), self.subset_limit, nodes)
        # rounded, so that equal Jaccard sums reached in a different order are one tier
        scored = sorted(((round(subgraph_similarity(g_roi, whole, g_ref, s), 9), s) for s in candidates),
                        key=lambda x: -x[0])
        maps: list[SceneMap] = []
        for similarity, tier in itertools.groupby(scored, key=lambda x: x[0]):
            if similarity < self.min_similarity or len(maps) >= top_k:
                break
            # equally similar subgraphs (the Jaccard scores tie often) are ranked by how
            # many objects they match and how well their similarity carries the RoI
            # objects onto their matches, not by the order of the objects in the file
            aligned = [a for a in (self._assign(roi, g_roi, ref, g_ref, s) for _, s in tier)
                       if a is not None]
            for pairs, sim, _ in sorted(aligned, key=lambda a: (-len(a[0]), a[2])):
                if len(maps) >= top_k:
                    break
                maps.append(self._map(roi, ref, pairs, sim, 1.0 - similarity))
        return _result(maps, roi_ids, started)

    def _assign(self, roi: list[ObjectSummary], g_roi: SceneGraph, ref: list[ObjectSummary],
                g_ref: SceneGraph, subset: tuple[int, ...]
                ) -> tuple[list[tuple[int, int]], Similarity, float] | None:
        """Node matching on relation histograms, then the centroid similarity fit (proper or
        mirrored) that carries the matched objects' points closest to their matches', with
        that distance (``_shape_gap``); None: no match.

        Node matchings of equal histogram cost (same-label objects with the same
        relations) are told apart by that distance, not by the order of the objects.
        """
        sub = list(subset)
        whole = tuple(range(len(roi)))
        feats = np.stack([g_roi.node_feature(i, whole) for i in whole])
        sub_feats = np.stack([g_ref.node_feature(j, subset) for j in sub])
        c = np.abs(feats[:, None] - sub_feats[None]).sum(axis=2)
        same = np.array([[a.label is not None and a.label == ref[j].label for j in sub] for a in roi])
        c = np.where(same, c, PROHIBITIVE)
        best: tuple[list[tuple[int, int]], Similarity, float] | None = None
        for rows, cols in equal_cost_assignments(c, self.max_enumerated):
            pairs = [(int(r), sub[int(k)]) for r, k in zip(rows, cols) if c[r, k] < PROHIBITIVE]
            if not pairs:
                continue
            src = np.stack([roi[i].centroid for i, _ in pairs])
            dst = np.stack([ref[j].centroid for _, j in pairs])
            for mirror in (False, True):
                sim = fit_similarity(src, dst, mirror)
                gap = _shape_gap(roi, ref, pairs, sim)
                if best is None or gap < best[2] - 1e-9:
                    best = (pairs, sim, gap)
        return best

    def _map(self, roi: list[ObjectSummary], ref: list[ObjectSummary], pairs: list[tuple[int, int]],
             sim: Similarity, cost: float) -> SceneMap:
        """The similarity, then every matched object ICP-aligned onto its match."""
        control, disp = [], []
        matched = dict(pairs)
        for i, o in enumerate(roi):
            moved = sim(o.points)
            control.append(o.points)
            if i in matched:
                icp = rigid_icp(moved, ref[matched[i]].points)
                disp.append(icp(moved) - moved)
            else:
                disp.append(np.zeros_like(moved))
        matches = {o.id: (ref[matched[i]].id if i in matched else None) for i, o in enumerate(roi)}
        points = np.concatenate(control)
        return as_scene_map(sim, cost, matches, points, points, np.concatenate(disp))
