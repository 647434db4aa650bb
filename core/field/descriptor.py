"""Context descriptor field D_Phi(q; S, r) of paper Eq. 1 and supplement A.1, in numpy.

For a query q the field gathers the scene keypoints within radius r (the
nearest ``max_tokens`` of them: a deterministic cap, so D is a function of the
scene), builds one token per neighbour, Concat(d_theta(|q - p| / r),
s_phi(label(p))), prepends a learned [CLS] token and runs a post-norm
transformer encoder; the CLS output goes through a final LayerNorm and a
linear head and is L2-normalised. Tokens depend only on distances and labels,
so D is invariant to rigid motions and mirrors of the whole scene.

The network is defined and trained in torch (``train/field_torch.py``) and
stored as a plain ``.npz`` array file (no pickle: ``np.load(allow_pickle=False)``);
this module holds its config, the weight files, the neighbourhoods and the
field as a callable, ``forward.py`` the numpy forward pass: the inference path
needs only numpy and scipy.
"""
from __future__ import annotations

import hashlib
import json
import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import BadInput
from ..threads import SINGLE_THREADED_BLAS, thread_budget
from .forward import FusedWeights, forward

if TYPE_CHECKING:
    from ..scene.keypoints import KeypointScene

FIELD_FORMAT = "scene-analogy.field/1"


@dataclass(frozen=True)
class FieldConfig:
    """Sizes of the descriptor network (the paper's structure, sized for a CPU)."""

    num_classes: int
    radius: float = 0.75
    max_tokens: int = 32
    context_points: int = 16          # keypoints per object the field sees as context
    dist_hidden: int = 16
    dist_dim: int = 32
    sem_dim: int = 32
    layers: int = 3
    heads: int = 8
    ff: int = 128
    out_dim: int = 256
    ln_eps: float = 1e-5
    pair_hidden: int = 0              # pairwise-distance attention bias (0: the paper's field)

    @property
    def width(self) -> int:
        return self.dist_dim + self.sem_dim


@dataclass(frozen=True)
class FieldWeights:
    """A descriptor network: its config and named parameter arrays (float32)."""

    config: FieldConfig
    arrays: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)   # e.g. {"trained": false, "note": ...}


def parameter_shapes(cfg: FieldConfig) -> dict[str, tuple[int, ...]]:
    """Every parameter of the network and its shape (torch ``nn.Linear`` layout: (out, in))."""
    w = cfg.width
    shapes: dict[str, tuple[int, ...]] = {
        "dist.w1": (cfg.dist_hidden, 1), "dist.b1": (cfg.dist_hidden,),
        "dist.w2": (cfg.dist_dim, cfg.dist_hidden), "dist.b2": (cfg.dist_dim,),
        "sem.table": (cfg.num_classes, cfg.sem_dim),
        "cls": (w,),
        "final_ln.w": (w,), "final_ln.b": (w,),
        "head.w": (cfg.out_dim, w), "head.b": (cfg.out_dim,),
    }
    if cfg.pair_hidden:
        shapes.update({"pair.w1": (cfg.pair_hidden, 1), "pair.b1": (cfg.pair_hidden,),
                       "pair.w2": (cfg.layers * cfg.heads, cfg.pair_hidden),
                       "pair.b2": (cfg.layers * cfg.heads,)})
    for i in range(cfg.layers):
        p = f"layer{i}."
        shapes.update({
            p + "attn.in_w": (3 * w, w), p + "attn.in_b": (3 * w,),
            p + "attn.out_w": (w, w), p + "attn.out_b": (w,),
            p + "ln1.w": (w,), p + "ln1.b": (w,),
            p + "ff.w1": (cfg.ff, w), p + "ff.b1": (cfg.ff,),
            p + "ff.w2": (w, cfg.ff), p + "ff.b2": (w,),
            p + "ln2.w": (w,), p + "ln2.b": (w,),
        })
    return shapes


def parameter_count(cfg: FieldConfig) -> int:
    return int(sum(np.prod(s) for s in parameter_shapes(cfg).values()))


# ----------------------------------------------------------------------------------------
# weight files
# ----------------------------------------------------------------------------------------

def save_field(weights: FieldWeights, path: str | os.PathLike) -> None:
    """Write the weights as a plain .npz (config and meta as a JSON string array)."""
    header = json.dumps({"format": FIELD_FORMAT, "config": asdict(weights.config),
                         "meta": weights.meta})
    arrays = {k: np.asarray(v, dtype=np.float32) for k, v in weights.arrays.items()}
    tmp = Path(str(path) + ".tmp.npz")
    np.savez_compressed(tmp, __header__=np.array(header), **arrays)
    os.replace(tmp, path)


def load_field(path: str | os.PathLike) -> FieldWeights:
    """Read and validate a weight file; never unpickles anything."""
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as data:
            header = json.loads(str(data["__header__"]))
            arrays = {k: data[k] for k in data.files if k != "__header__"}
    except FileNotFoundError:
        raise BadInput(f"{p}: field weight file not found") from None
    except (OSError, ValueError, KeyError) as exc:
        raise BadInput(f"{p}: not a field weight file ({exc})") from None
    if header.get("format") != FIELD_FORMAT:
        raise BadInput(f"{p}: format is {header.get('format')!r}, expected '{FIELD_FORMAT}'")
    try:
        cfg = FieldConfig(**header["config"])
    except TypeError as exc:
        raise BadInput(f"{p}: bad field config ({exc})") from None
    expected = parameter_shapes(cfg)
    for name, shape in expected.items():
        if name not in arrays:
            raise BadInput(f"{p}: parameter '{name}' is missing")
        if tuple(arrays[name].shape) != shape:
            raise BadInput(f"{p}: parameter '{name}' has shape {arrays[name].shape}, expected {shape}")
        if not np.all(np.isfinite(arrays[name])):
            raise BadInput(f"{p}: parameter '{name}' contains non-finite values")
    arrays = {k: np.ascontiguousarray(arrays[k], dtype=np.float32) for k in expected}
    return FieldWeights(cfg, arrays, header.get("meta", {}))


# ----------------------------------------------------------------------------------------
# neighbourhoods B(q; S, r)
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Neighbourhoods:
    """Per query: normalised distances |q - p| / r, classes and a validity mask, (Q, K),
    and the normalised offsets (p - q) / r, (Q, K, 3), whose pairwise distances the
    field's optional attention bias reads.

    Neighbours are sorted by distance, so padding always comes last in a row.
    """

    distance: np.ndarray   # float32
    classes: np.ndarray    # int64
    mask: np.ndarray       # bool, True = real neighbour
    offsets: np.ndarray    # float32, zero for padding

    def rows(self, index: np.ndarray) -> "Neighbourhoods":
        """The given queries, without the columns that are padding for all of them."""
        mask = self.mask[index]
        used = int(mask.sum(axis=1).max()) if len(index) else 0
        return Neighbourhoods(self.distance[index, :used], self.classes[index, :used],
                              mask[:, :used], self.offsets[index, :used])

    def buckets(self, tokens: int, min_rows: int = 64) -> list[tuple[np.ndarray, "Neighbourhoods"]]:
        """The queries grouped by neighbour count, in pieces of about ``tokens`` tokens:
        (query indices, their neighbourhoods). A count with fewer than ``min_rows``
        queries shares a group with the next counts (padded to the largest), so that no
        product is too small to keep the cores busy; large groups carry no padding."""
        count = self.mask.sum(axis=1)
        order = np.argsort(count, kind="stable")
        groups, pending = [], []
        for group in np.split(order, np.flatnonzero(np.diff(count[order])) + 1):
            pending.append(group)
            if sum(len(g) for g in pending) >= min_rows:
                groups.append(np.concatenate(pending))
                pending = []
        if pending and len(order):
            groups.append(np.concatenate(pending))
        out = []
        for group in groups:
            k = int(count[group[-1]])
            rows = max(1, tokens // (k + 1))
            for s in range(0, len(group), rows):
                index = group[s:s + rows]
                out.append((index, Neighbourhoods(self.distance[index, :k], self.classes[index, :k],
                                                  self.mask[index, :k], self.offsets[index, :k])))
        return out

    def pair_distance(self) -> np.ndarray:
        """|p_i - p_j| / r between the neighbours of each query, (Q, K, K)."""
        total = None
        for axis in range(3):
            step = self.offsets[:, :, None, axis] - self.offsets[:, None, :, axis]
            step *= step
            total = step if total is None else np.add(total, step, out=total)
        return np.sqrt(total, out=total)


def gather_neighbourhoods(kp: "KeypointScene", queries: np.ndarray, radius: float,
                          max_tokens: int) -> Neighbourhoods:
    """The nearest ``max_tokens`` keypoints within ``radius`` of each query (deterministic cap).

    Callers pass the scene's context keypoints (``KeypointScene.context``): a
    coarser sampling per object, so that the capped token set spans the
    neighbouring objects rather than only the nearest surface.
    """
    q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    k = min(max_tokens, len(kp.points))
    if k == 0 or len(q) == 0:
        n = len(q)
        return Neighbourhoods(np.zeros((n, 0), np.float32), np.zeros((n, 0), np.int64),
                              np.zeros((n, 0), bool), np.zeros((n, 0, 3), np.float32))
    dist, idx = kp.tree.query(q, k=k, distance_upper_bound=radius)
    dist = dist.reshape(len(q), k)
    idx = idx.reshape(len(q), k)
    mask = np.isfinite(dist)
    safe = np.where(mask, idx, 0)
    offsets = np.where(mask[..., None], (kp.points[safe] - q[:, None, :]) / radius, 0.0)
    return Neighbourhoods(np.where(mask, dist / radius, 0.0).astype(np.float32),
                          np.where(mask, kp.classes[safe], 0), mask, offsets.astype(np.float32))


def torch_available() -> bool:
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


# Bucket threads by default at most: each holds the GIL for part of every bucket, so more
# of them scale less and keep another Python thread (Blender's UI) waiting longer. On 2
# cores, 3 x 8,000 queries took 1.20 s with 2 threads, 1.40 s with 4 and 1.61 s with 8,
# while a thread waking every millisecond waited 1.6, 3.8 and 7.8 ms (99th percentile);
# with the old single thread and a 2-thread BLAS, 2.38 s and 0.5 ms. More cores than 2 are
# unmeasured: the cap bounds that wait where they are many (python -m core.bench.responsiveness).
BUCKET_THREADS = 4


@dataclass(frozen=True)
class DescriptorField:
    """The learned field as a callable on (scene keypoints, query points).

    ``backend`` "numpy" (always available) or "torch" (the same network in torch;
    parity with numpy is tested); "auto" picks torch when installed. Queries are
    evaluated in buckets of one neighbour count (``Neighbourhoods.buckets``) of
    about ``bucket_tokens`` tokens each. The numpy backend keeps the BLAS to one
    thread and spreads the buckets over ``threads`` threads (0: the process's
    ``thread_budget``, at most ``BUCKET_THREADS``), see ``core/threads.py``;
    where the BLAS cannot be kept to one thread (no threadpoolctl) the buckets
    run one at a time, as two levels of threads were twice as slow as one. The
    results do not depend on the number of threads.

    The threads are the field's own, started on the first ``describe`` and
    kept for the next ones (idle between them), and the largest buckets go
    first, so that the last one to finish is a small one: an estimate's few
    calls of 100-1,000 queries (the region, a pruned reference) ran at 22
    GFLOP/s with a pool started per call in submission order, against 28-42
    with both (``python -m core.bench``'s fixture, 2 cores).
    """

    weights: FieldWeights
    backend: str = "numpy"
    bucket_tokens: int = 2048
    threads: int = 0

    def __post_init__(self) -> None:
        if self.backend not in ("numpy", "torch", "auto"):
            raise ValueError(f"unknown field backend {self.backend!r}")
        if self.backend == "auto":
            object.__setattr__(self, "backend", "torch" if torch_available() else "numpy")

    @property
    def dim(self) -> int:
        return self.weights.config.out_dim

    @cached_property
    def fingerprint(self) -> str:
        """What the field's values depend on: config, parameters and backend (a hex digest)."""
        h = hashlib.sha256(json.dumps([asdict(self.weights.config), self.backend],
                                      sort_keys=True).encode())
        for name in sorted(self.weights.arrays):
            h.update(name.encode())
            h.update(np.ascontiguousarray(self.weights.arrays[name]).tobytes())
        return h.hexdigest()

    @cached_property
    def _forward(self) -> Callable[[Neighbourhoods], np.ndarray]:
        if self.backend == "torch":
            from ..train.field_torch import numpy_interface
            return numpy_interface(self.weights)
        fused = FusedWeights.of(self.weights)
        return lambda nb: forward(fused, nb)

    @property
    def workers(self) -> int:
        """The threads ``describe`` spreads the buckets over."""
        if self.backend == "torch" or not SINGLE_THREADED_BLAS.active:
            return 1
        return self.threads or min(thread_budget(), BUCKET_THREADS)

    @cached_property
    def _pool(self) -> ThreadPoolExecutor:
        return ThreadPoolExecutor(self.workers, thread_name_prefix="descriptor-field")

    def describe(self, kp: "KeypointScene", queries: np.ndarray) -> np.ndarray:
        """D(q; S, r) for (Q, 3) queries, (Q, out_dim) float32."""
        cfg = self.weights.config
        q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
        nb = gather_neighbourhoods(kp.context(cfg.context_points), q, cfg.radius, cfg.max_tokens)
        pieces = sorted(nb.buckets(self.bucket_tokens), key=lambda piece: -piece[1].distance.size)
        out = np.empty((len(q), cfg.out_dim), dtype=np.float32)
        with nullcontext() if self.backend == "torch" else SINGLE_THREADED_BLAS:
            if self.workers > 1 and len(pieces) > 1:
                values = list(self._pool.map(self._forward, [bucket for _, bucket in pieces]))
            else:
                values = [self._forward(bucket) for _, bucket in pieces]
        for (index, _), v in zip(pieces, values):
            out[index] = v
        return out
