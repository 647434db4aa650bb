"""A descriptor field that meters itself: queries evaluated, their FLOPs, seconds spent.

Any field is metered for its queries and seconds; a network field also for its
FLOPs (the hand-crafted field's histograms are no matrix work, so it has none).
The field's rate is counted on the queries it actually evaluates (after
pruning, so pruning cannot inflate it), in the network's nominal FLOPs (those
of the paper's structure at each query's token count; the fused forward of
``field/forward.py`` executes fewer, as model-FLOP utilisation is counted).
It is also broken down by the size of the calls (``by_call_size``): an
estimate makes a few calls of a few hundred queries (the region, a pruned
reference), whose buckets keep the cores less busy than a large call's.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field as dataclass_field

import numpy as np

from ..field.descriptor import DescriptorField, FieldConfig, gather_neighbourhoods
from ..field.handcrafted import HandcraftedField
from ..scene.keypoints import KeypointScene


def field_flops(cfg: FieldConfig, neighbours: np.ndarray | float) -> np.ndarray | float:
    """FLOPs (2 per multiply-add) of one forward pass with ``neighbours`` tokens + CLS."""
    t, w, k = np.asarray(neighbours) + 1.0, cfg.width, np.asarray(neighbours)
    full = 2 * t * w * 3 * w + 4 * t * t * w + 2 * t * w * w + 4 * t * w * cfg.ff
    last = 2 * t * w * 2 * w + 2 * w * w + 4 * t * w + 2 * w * w + 4 * w * cfg.ff
    tokens = 2 * k * (cfg.dist_hidden + cfg.dist_hidden * cfg.dist_dim)
    return (cfg.layers - 1) * full + last + tokens + 2 * w * cfg.out_dim


@dataclass
class MeteredField:
    """Wraps a field; counting happens outside the timed call."""

    field: DescriptorField | HandcraftedField
    queries: int = 0
    tokens: int = 0               # neighbours over all queries
    flops: float = 0.0
    seconds: float = 0.0
    calls: list[tuple[int, float, float]] = dataclass_field(default_factory=list)   # queries, FLOPs, s

    @property
    def dim(self) -> int:
        return self.field.dim

    @property
    def fingerprint(self) -> str:
        return self.field.fingerprint

    @property
    def is_network(self) -> bool:
        return isinstance(self.field, DescriptorField)

    def describe(self, kp: KeypointScene, queries: np.ndarray) -> np.ndarray:
        q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
        start = time.perf_counter()
        out = self.field.describe(kp, q)
        seconds = time.perf_counter() - start
        flops, tokens = 0.0, 0
        if self.is_network:
            cfg = self.field.weights.config
            nb = gather_neighbourhoods(kp.context(cfg.context_points), q, cfg.radius, cfg.max_tokens)
            counts = nb.mask.sum(axis=1)
            flops, tokens = float(np.sum(field_flops(cfg, counts))), int(counts.sum())
        self.queries += len(q)
        self.tokens += tokens
        self.flops += flops
        self.seconds += seconds
        self.calls.append((len(q), flops, seconds))
        return out

    def by_call_size(self, edges: tuple[int, ...] = (100, 200, 1000, 3000)) -> list[dict]:
        """The calls grouped by their number of queries (bands split at ``edges``): per band
        its calls, queries, share of the field's time and achieved GFLOP/s."""
        bounds = (0, *edges, None)
        out = []
        for low, high in zip(bounds[:-1], bounds[1:]):
            mine = [c for c in self.calls if c[0] >= low and (high is None or c[0] < high)]
            if not mine:
                continue
            flops, seconds = sum(c[1] for c in mine), sum(c[2] for c in mine)
            out.append({"queries_from": low, "queries_below": high, "calls": len(mine),
                        "queries": sum(c[0] for c in mine),
                        "share_of_seconds": round(seconds / max(self.seconds, 1e-12), 3),
                        "achieved_gflops": round(flops / max(seconds, 1e-12) / 1e9, 2)})
        return out

    def reset(self) -> None:
        self.queries, self.tokens, self.flops, self.seconds = 0, 0, 0.0, 0.0
        self.calls.clear()
