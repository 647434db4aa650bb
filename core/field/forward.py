"""The descriptor network's forward pass in numpy, batched for a CPU (paper Eq. 1, supp. A.1).

The network is the one of ``descriptor.py`` (tokens Concat(d_theta, s_phi) and
a [CLS] token through post-norm transformer encoder layers, final LayerNorm,
linear head, L2 normalisation). This module evaluates it on one *bucket* of
queries: queries with (nearly) the same number of neighbours, so that little
or no token is padding and every step is a dense matrix product over the
whole bucket:

- float32 throughout; scores are laid out (heads, queries, keys, queries'
  tokens), so the softmax over keys runs over whole slabs instead of rows of a
  dozen numbers;
- fused steps, exact up to float rounding: the first layer's query/key/value
  projection of a token is the distance MLP's hidden layer times one product
  matrix plus a per-class table (both embeddings are linear in it), and the
  [CLS] token's is a constant; the pairwise attention bias is evaluated for
  all layers and heads at once in its final layout;
- the last layer computes only the [CLS] row (the only one the head reads),
  with its keys and values folded into the query side: scores are
  x_j . (W_k^T q) and the output is W_v (sum_j p_j x_j) + b_v, which never
  projects the other tokens.

``FusedWeights.of`` precomputes the products once per network.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .descriptor import FieldWeights, Neighbourhoods


@dataclass(frozen=True)
class FusedWeights:
    """A network's weights with the products of the fused steps precomputed (float32)."""

    weights: "FieldWeights"
    qkv0_hidden: np.ndarray    # (dist_hidden, 3w): first layer's projection of the distance MLP's hidden layer
    qkv0_class: np.ndarray     # (classes, 3w): first layer's projection of each semantic
                               # embedding, plus the layer's and the distance MLP's biases
    qkv0_cls: np.ndarray       # (3w,): first layer's projection of the [CLS] token
    qkv_w: tuple[np.ndarray, ...]   # per middle layer (1 .. L-2): its (3w, w) projection, query rows scaled
    qkv_b: tuple[np.ndarray, ...]   # ... and its (3w,) bias
    last_q: np.ndarray         # (w, w) last layer's query projection, transposed, scaled
    last_q_bias: np.ndarray    # (w,)
    last_k: np.ndarray         # (heads, w/heads, w) last layer's key projection per head
    last_v: np.ndarray         # (heads, w, w/heads) last layer's value projection per head, transposed
    last_v_bias: np.ndarray    # (w,)

    @classmethod
    def of(cls, weights: "FieldWeights") -> "FusedWeights":
        a, cfg = weights.arrays, weights.config
        w, h, dd = cfg.width, cfg.heads, cfg.dist_dim
        # 1/sqrt(d_head) of the attention scores, folded into each layer's query rows
        scale = np.ones((3 * w, 1))
        scale[:w] = 1.0 / np.sqrt(w // h)

        def scaled(i: int) -> tuple[np.ndarray, np.ndarray]:
            p = f"layer{i}.attn."
            return a[p + "in_w"] * scale, a[p + "in_b"] * scale[:, 0]

        in_w, in_b = scaled(0)
        last_w, last_b = scaled(cfg.layers - 1)
        middle = [scaled(i) for i in range(1, cfg.layers - 1)]

        def f32(x: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(x, dtype=np.float32)

        return cls(weights,
                   qkv0_hidden=f32((in_w[:, :dd] @ a["dist.w2"]).T),
                   qkv0_class=f32(a["sem.table"] @ in_w[:, dd:].T + in_w[:, :dd] @ a["dist.b2"]
                                  + in_b),
                   qkv0_cls=f32(in_w @ a["cls"] + in_b),
                   qkv_w=tuple(f32(wi) for wi, _ in middle), qkv_b=tuple(f32(bi) for _, bi in middle),
                   last_q=f32(last_w[:w].T), last_q_bias=f32(last_b[:w]),
                   last_k=f32(last_w[w:2 * w].reshape(h, w // h, w)),
                   last_v=f32(last_w[2 * w:].reshape(h, w // h, w).transpose(0, 2, 1)),
                   last_v_bias=f32(last_b[2 * w:]))


def layer_norm(x: np.ndarray, w: np.ndarray, b: np.ndarray, eps: float) -> np.ndarray:
    """LayerNorm over the last axis of (N, width) rows."""
    inv_n = np.float32(1.0 / x.shape[-1])
    d = x - (np.einsum("ij->i", x) * inv_n)[:, None]
    var = np.einsum("ij,ij->i", d, d)
    var *= inv_n
    var += np.float32(eps)
    d *= (1.0 / np.sqrt(var, out=var))[:, None]
    d *= w
    d += b
    return d


def _linear(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = x @ w.T
    out += b
    return out


def pair_bias(fused: FusedWeights, nb: "Neighbourhoods", layers: int) -> np.ndarray:
    """Attention bias from neighbour-to-neighbour distances for the first ``layers`` layers,
    (layers * heads, Q, K, K), of neighbour tokens only ([CLS] has none).

    Beyond the paper: its tokens carry only |q - p| and the label, so the field
    sees a multiset of distances and cannot tell how the neighbours are arranged
    relative to each other (which side of the desk the chair is on). An MLP of
    |p_i - p_j| / r adds a learned bias per layer and head to the attention
    score of token i on token j; distances between neighbours are invariant to
    rigid motions and mirrors, so the field stays so. The MLP runs
    hidden-units-first, so that its output is already in the layout of the scores.
    """
    a, heads = fused.weights.arrays, fused.weights.config.heads
    n, k = nb.distance.shape
    hidden = a["pair.w1"] * nb.pair_distance().reshape(1, -1)
    hidden += a["pair.b1"][:, None]
    np.maximum(hidden, 0.0, out=hidden)
    rows = layers * heads
    out = a["pair.w2"][:rows] @ hidden
    out += a["pair.b2"][:rows, None]
    return out.reshape(rows, n, k, k)


def softmax_over_keys(scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exponentials of (heads, Q, keys, tokens) scores, shifted, and their sums over keys.

    The shift is each (head, query) slab's maximum, one reduction instead of one
    per token's column: softmax is exact under any shift of a column, and a
    column whose scores all lie beyond float32's exponent range below the slab's
    maximum (its sum underflows) is shifted by its own maximum instead.
    """
    weights = scores - scores.max(axis=(2, 3), keepdims=True)
    np.exp(weights, out=weights)
    total = weights.sum(axis=2)
    low = total < np.float32(1e-30)
    if np.any(low):
        h, q, t = np.nonzero(low)
        column = scores[h, q, :, t]                                    # (n, keys)
        column = np.exp(column - column.max(axis=1, keepdims=True))
        weights[h, q, :, t] = column
        total[h, q, t] = column.sum(axis=1)
    return weights, total


def _feed_forward(a: dict[str, np.ndarray], p: str, eps: float, attended: np.ndarray,
                  residual: np.ndarray) -> np.ndarray:
    """Output projection, residual, LayerNorm, ReLU feed-forward, residual, LayerNorm."""
    y = _linear(attended, a[p + "attn.out_w"], a[p + "attn.out_b"])
    y += residual
    y = layer_norm(y, a[p + "ln1.w"], a[p + "ln1.b"], eps)
    f = _linear(y, a[p + "ff.w1"], a[p + "ff.b1"])
    np.maximum(f, 0.0, out=f)
    g = _linear(f, a[p + "ff.w2"], a[p + "ff.b2"])
    g += y
    return layer_norm(g, a[p + "ln2.w"], a[p + "ln2.b"], eps)


def _first_qkv(fused: FusedWeights, hidden: np.ndarray, classes: np.ndarray) -> np.ndarray:
    """Layer 0's query/key/value rows, (Q, 1 + K, 3w), from the distance MLP's hidden layer."""
    n, k = classes.shape
    qkv = np.empty((n, k + 1, fused.qkv0_cls.shape[0]), dtype=np.float32)
    qkv[:, 0] = fused.qkv0_cls
    tok = hidden @ fused.qkv0_hidden
    tok += fused.qkv0_class[classes.reshape(-1)]
    qkv[:, 1:] = tok.reshape(n, k, qkv.shape[2])
    return qkv


def _last_layer(fused: FusedWeights, x: np.ndarray, key_bias: np.ndarray | None) -> np.ndarray:
    """The last encoder layer's [CLS] row, (Q, w), from its input tokens (Q, T, w)."""
    a, cfg = fused.weights.arrays, fused.weights.config
    n, _, w = x.shape
    heads = cfg.heads
    cls = x[:, 0]
    q = cls @ fused.last_q
    q += fused.last_q_bias
    folded = np.matmul(q.reshape(n, heads, -1).transpose(1, 0, 2), fused.last_k)  # (H, Q, w)
    scores = np.matmul(folded.transpose(1, 0, 2), x.transpose(0, 2, 1))          # (Q, H, T)
    if key_bias is not None:
        scores[:, :, 1:] += key_bias[:, None, :]
    scores -= scores.max(axis=-1, keepdims=True)
    np.exp(scores, out=scores)
    scores /= scores.sum(axis=-1, keepdims=True)
    mixed = np.matmul(scores, x)                                                  # (Q, H, w)
    attended = np.matmul(mixed.transpose(1, 0, 2), fused.last_v)                  # (H, Q, w/H)
    attended = np.ascontiguousarray(attended.transpose(1, 0, 2)).reshape(n, w)
    attended += fused.last_v_bias
    return _feed_forward(a, f"layer{cfg.layers - 1}.", cfg.ln_eps, attended, cls)


def forward(fused: FusedWeights, nb: "Neighbourhoods") -> np.ndarray:
    """D for one bucket of neighbourhoods: (Q, out_dim) float32, unit length.

    Padding (``nb.mask`` False, always after a row's neighbours) is masked out as a key.
    """
    a, cfg = fused.weights.arrays, fused.weights.config
    key_bias = None if nb.mask.all() else np.where(nb.mask, 0.0, -1e30).astype(np.float32)
    n, k = nb.distance.shape
    t, w, heads = k + 1, cfg.width, cfg.heads
    dh = w // heads
    hidden = nb.distance.reshape(-1, 1) * a["dist.w1"][:, 0]
    hidden += a["dist.b1"]
    np.maximum(hidden, 0.0, out=hidden)
    x = np.empty((n, t, w), dtype=np.float32)
    x[:, 0] = a["cls"]
    x[:, 1:, :cfg.dist_dim] = _linear(hidden, a["dist.w2"], a["dist.b2"]).reshape(n, k, cfg.dist_dim)
    x[:, 1:, cfg.dist_dim:] = a["sem.table"][nb.classes]
    x = x.reshape(n * t, w)
    bias = (pair_bias(fused, nb, cfg.layers - 1)
            if cfg.pair_hidden and k and cfg.layers > 1 else None)
    for i in range(cfg.layers - 1):
        p = f"layer{i}."
        qkv = (_first_qkv(fused, hidden, nb.classes) if i == 0
               else _linear(x, fused.qkv_w[i - 1], fused.qkv_b[i - 1]))
        qkv = qkv.reshape(n, t, 3, heads, dh)
        scores = np.matmul(qkv[:, :, 1].transpose(2, 0, 1, 3),      # keys (H, Q, T, dh)
                           qkv[:, :, 0].transpose(2, 0, 3, 1))      # queries (H, Q, dh, T)
        if bias is not None:
            scores[:, :, 1:, 1:] += bias[i * heads:(i + 1) * heads]
        if key_bias is not None:
            scores[:, :, 1:] += key_bias[None, :, :, None]
        scores, total = softmax_over_keys(scores)
        attended = np.matmul(scores.transpose(0, 1, 3, 2), qkv[:, :, 2].transpose(2, 0, 1, 3))
        attended *= np.reciprocal(total, out=total)[..., None]
        attended = np.ascontiguousarray(attended.transpose(1, 2, 0, 3)).reshape(n * t, w)
        x = _feed_forward(a, p, cfg.ln_eps, attended, x)
    cls = _last_layer(fused, x.reshape(n, t, w), key_bias)
    out = _linear(layer_norm(cls, a["final_ln.w"], a["final_ln.b"], cfg.ln_eps),
                  a["head.w"], a["head.b"])
    out /= np.maximum(np.sqrt(np.einsum("ij,ij->i", out, out)), 1e-12)[:, None]
    return out
