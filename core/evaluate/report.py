"""The evaluation report: paper Table 1 layout in markdown and JSON, and figures.

Rows are methods; columns PCP@{0.25, 0.5}, bijectivity PCP@{0.25, 0.5},
Chamfer accuracy@{0.15, 0.20} and the median wall time per pair (one forward
estimate). Each metric is the mean over the pairs of a set where it is
defined (PCP needs point ground truth, Bi-PCP a common group); "—" marks a
metric a set does not have. The lenient scores have tables of their own:
symmetry-lenient PCP, and the bijectivity PCP that also counts a round trip
onto an identical instance of the object (``pairs.round_trip_alternatives``).
Under the PCP columns an italic last row gives the yardstick of
``harness.placement_reference`` (the canonical placement on the true
counterpart): it is not a method and takes no part in the bold "best".
Figures are top-down views (x-y plane): the target room with the RoI points,
the reference room with the ground truth, and each method's mapped points.
matplotlib is imported only by the figure functions (it is a development
dependency, not one of the estimator's).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .harness import CHAMFER_ALPHAS, PCP_ALPHAS, PairScore, ReferenceScore
from .pairs import GROUP, HARD, HARD_TAGS, PROCEDURAL, ScenePair

REPORT_FORMAT = "scene-analogy.evaluation/1"
REFERENCE_NAME = "*Same canonical place on the true counterpart (yardstick, not a method)*"


Scored = PairScore | ReferenceScore
"""A record of one pair, by a method or by the yardstick: both carry ``family`` and ``tag``."""


@dataclass(frozen=True)
class EvalSet:
    """A named subset of the pairs, reported as one table."""

    key: str
    title: str
    selects: Callable[[Scored], bool]


EVAL_SETS: tuple[EvalSet, ...] = (
    EvalSet("procedural", "Procedurally generated pairs (paper recipe, supplement C.3)",
            lambda s: s.family == PROCEDURAL),
    EvalSet("group", "Group-level pairs (like the paper's manually collected pairs; "
            "1 in 6 without a common group)", lambda s: s.family == GROUP),
    EvalSet("hard", "Hard set (all variations)", lambda s: s.family == HARD),
    *(EvalSet(f"hard/{t}", f"Hard set: {t}", (lambda tag: lambda s: s.family == HARD
                                                  and s.tag == tag)(t)) for t in HARD_TAGS),
)


@dataclass(frozen=True)
class TableRow:
    method: str
    pairs: int
    pcp: dict[float, float | None]
    pcp_symmetric: dict[float, float | None]
    bi_pcp: dict[float, float | None]
    bi_pcp_lenient: dict[float, float | None]
    chamfer_accuracy: dict[float, float | None]
    median_time_s: float | None

    def to_json(self) -> dict[str, Any]:
        def keyed(d: dict[float, float | None]) -> dict[str, float | None]:
            return {f"{k:g}": (None if v is None else round(v, 4)) for k, v in d.items()}

        return {"method": self.method, "pairs": self.pairs, "pcp": keyed(self.pcp),
                "pcp_symmetric": keyed(self.pcp_symmetric), "bi_pcp": keyed(self.bi_pcp),
                "bi_pcp_lenient": keyed(self.bi_pcp_lenient),
                "chamfer_accuracy": keyed(self.chamfer_accuracy),
                "median_time_s": None if self.median_time_s is None else round(self.median_time_s, 3)}


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def table_rows(scores: Sequence[PairScore], methods: Sequence[str],
               selects: Callable[[Scored], bool]) -> list[TableRow]:
    """One row per method: means over the selected pairs where each metric is defined."""
    rows = []
    for name in methods:
        mine = [s for s in scores if s.method == name and selects(s)]
        if not mine:
            continue

        def metric(field: str, alphas: tuple[float, ...]) -> dict[float, float | None]:
            vals = [getattr(s, field) for s in mine if getattr(s, field) is not None]
            return {a: _mean([v[a] for v in vals]) for a in alphas}

        times = [s.time_s for s in mine]
        rows.append(TableRow(name, len(mine), metric("pcp", PCP_ALPHAS),
                             metric("pcp_symmetric", PCP_ALPHAS), metric("bi_pcp", PCP_ALPHAS),
                             metric("bi_pcp_lenient", PCP_ALPHAS),
                             metric("chamfer_accuracy", CHAMFER_ALPHAS),
                             float(np.median(times)) if times else None))
    return rows


def reference_row(references: Sequence[ReferenceScore],
                  selects: Callable[[Scored], bool]) -> TableRow | None:
    """The yardstick's means over the selected pairs (PCP only); None where it has none."""
    mine = [r for r in references if selects(r)]
    if not mine:
        return None
    return TableRow(REFERENCE_NAME, len(mine),
                    {a: _mean([r.pcp[a] for r in mine]) for a in PCP_ALPHAS},
                    {a: _mean([r.pcp_symmetric[a] for r in mine]) for a in PCP_ALPHAS},
                    {a: None for a in PCP_ALPHAS}, {a: None for a in PCP_ALPHAS},
                    {a: None for a in CHAMFER_ALPHAS}, None)


def _cell(v: float | None, best: bool = False) -> str:
    if v is None:
        return "—"
    return f"**{v:.2f}**" if best else f"{v:.2f}"


def _best(rows: list[TableRow], get: Callable[[TableRow], float | None]) -> float | None:
    vals = [get(r) for r in rows if get(r) is not None]
    return max(vals) if vals else None


def markdown_table(rows: list[TableRow], lenient: bool = False,
                   reference: TableRow | None = None) -> str:
    """Table 1 layout; the best value of each column in bold; the yardstick row last.
    ``lenient``: the lenient scores (symmetry-lenient PCP, lenient Bi-PCP) instead."""
    pcp_field, bi_field = ("pcp_symmetric", "bi_pcp_lenient") if lenient else ("pcp", "bi_pcp")
    pcp_name, bi_name = ("Sym. PCP", "Lenient Bi-PCP") if lenient else ("PCP", "Bi-PCP")
    getters: list[tuple[str, Callable[[TableRow], float | None]]] = []
    for a in PCP_ALPHAS:
        getters.append((f"{pcp_name} {a:g}", lambda r, a=a: getattr(r, pcp_field)[a]))
    for a in PCP_ALPHAS:
        getters.append((f"{bi_name} {a:g}", lambda r, a=a: getattr(r, bi_field)[a]))
    if not lenient:
        for a in CHAMFER_ALPHAS:
            getters.append((f"Chamfer acc. {a:g}", lambda r, a=a: r.chamfer_accuracy[a]))
    head = ["Method", "pairs"] + [g[0] for g in getters]
    if not lenient:
        head.append("median s / pair")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    bests = [_best(rows, g) for _, g in getters]
    for r in rows + ([reference] if reference is not None else []):
        ranked = r is not reference
        cells = [r.method, str(r.pairs)]
        cells += [_cell(g(r), best=ranked and b is not None and g(r) is not None
                        and abs(g(r) - b) < 1e-9) for (_, g), b in zip(getters, bests)]
        if not lenient:
            cells.append("—" if r.median_time_s is None else f"{r.median_time_s:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def hard_by_tag_table(scores: Sequence[PairScore], methods: Sequence[str],
                      references: Sequence[ReferenceScore] = ()) -> str:
    """PCP@0.25 and Chamfer accuracy@0.15 per hard variation (near-miss: accuracy only),
    and the yardstick's PCP@0.25 as the last row."""
    head = ["Method"] + [f"{t} {m}" for t in HARD_TAGS for m in ("PCP 0.25", "CA 0.15")
                         if not (t == "near-miss" and m.startswith("PCP"))]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in methods:
        cells = [name]
        for t in HARD_TAGS:
            rows = table_rows(scores, [name], lambda s, t=t: s.family == HARD and s.tag == t)
            r = rows[0] if rows else None
            if t != "near-miss":
                cells.append(_cell(r.pcp[0.25] if r else None))
            cells.append(_cell(r.chamfer_accuracy[0.15] if r else None))
        lines.append("| " + " | ".join(cells) + " |")
    if any(r.family == HARD for r in references):
        cells = [REFERENCE_NAME]
        for t in HARD_TAGS:
            r = reference_row(references, lambda s, t=t: s.family == HARD and s.tag == t)
            if t != "near-miss":
                cells.append(_cell(r.pcp[0.25] if r else None))
            cells.append("—")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def build_tables(scores: Sequence[PairScore], methods: Sequence[str]) -> dict[str, list[TableRow]]:
    return {es.key: table_rows(scores, methods, es.selects) for es in EVAL_SETS}


def markdown_report(scores: Sequence[PairScore], methods: Sequence[str], header: str,
                    notes: Sequence[str], figures: Sequence[str],
                    references: Sequence[ReferenceScore] = ()) -> str:
    tables = build_tables(scores, methods)
    parts = [header]
    for es in EVAL_SETS[:3]:
        rows = tables[es.key]
        if not rows:
            continue
        parts += [f"## {es.title}: {rows[0].pairs} pairs", "",
                  markdown_table(rows, reference=reference_row(references, es.selects)), ""]
    if any(s.family == HARD for s in scores):
        parts += ["## Hard set by variation", "", hard_by_tag_table(scores, methods, references), ""]
    parts += ["## Lenient scores (reported beside PCP and Bi-PCP, never instead)", "",
              "Sym. PCP: each object against its best box symmetry. Lenient Bi-PCP: a round "
              "trip also counts where it lands on the same place of an identical instance of "
              "the object in its room (same label and box), under any box symmetry.", ""]
    for es in EVAL_SETS[:3]:
        rows = tables[es.key]
        if rows:
            parts += [f"{es.title}:", "", markdown_table(
                rows, lenient=True, reference=reference_row(references, es.selects)), ""]
    if notes:
        parts += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    if figures:
        parts += ["## Figures", ""] + [f"![{Path(f).stem}]({f})" for f in figures] + [""]
    return "\n".join(parts)


def json_report(scores: Sequence[PairScore], methods: Sequence[str],
                config: dict[str, Any], references: Sequence[ReferenceScore] = ()) -> dict[str, Any]:
    tables = build_tables(scores, methods)
    yardstick = {es.key: reference_row(references, es.selects) for es in EVAL_SETS}
    return {"format": REPORT_FORMAT, "config": config,
            "tables": {k: [r.to_json() for r in rows] for k, rows in tables.items()},
            "reference": {k: None if r is None else r.to_json() for k, r in yardstick.items()},
            "pairs": [s.to_json() for s in scores],
            "reference_pairs": [r.to_json() for r in references]}


# ----------------------------------------------------------------------------------------
# figures
# ----------------------------------------------------------------------------------------

def _draw_room(ax: Any, scene: Any, highlight: Sequence[str] = ()) -> None:
    for o in scene.objects:
        pts = o.points
        ax.scatter(pts[:, 0], pts[:, 1], s=0.6, c="0.25" if o.id in highlight else "0.75",
                   linewidths=0)
    if scene.corners is not None:
        ring = scene.corners[scene.corners[:, 2] <= scene.corners[:, 2].min() + 1e-3, :2]
        ring = np.vstack([ring, ring[:1]])
        ax.plot(ring[:, 0], ring[:, 1], color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_points(ax: Any, pts: np.ndarray, owner: np.ndarray) -> None:
    ok = np.all(np.isfinite(pts), axis=1)
    ax.scatter(pts[ok, 0], pts[ok, 1], s=1.5, c=owner[ok] % 10, cmap="tab10", vmin=0, vmax=9,
               linewidths=0)


def pair_figure(pair: ScenePair, scores: Sequence[PairScore], path: Path) -> None:
    """Target + RoI, reference + ground truth, and one panel per method's best map."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 2 + len(scores)
    fig, axes = plt.subplots(1, panels, figsize=(2.6 * panels, 2.8))
    _draw_room(axes[0], pair.target, pair.roi_ids)
    _draw_points(axes[0], pair.eval_points, pair.eval_owner)
    axes[0].set_title("target RoI", fontsize=8)
    matched = [m for m in pair.matches.values() if m is not None]
    _draw_room(axes[1], pair.reference, matched)
    if pair.ground_truth is not None:
        _draw_points(axes[1], pair.ground_truth[0], pair.eval_owner)
    axes[1].set_title("ground truth" if pair.mappable else "ground truth: unmappable", fontsize=8)
    for ax, s in zip(axes[2:], scores):
        _draw_room(ax, pair.reference)
        if s.mapped_points is not None:
            _draw_points(ax, s.mapped_points, pair.eval_owner)
        pcp25 = "" if s.pcp is None else f" PCP {s.pcp[0.25]:.2f}"
        ax.set_title(f"{s.method}\n{s.status}{pcp25}", fontsize=7)
    fig.suptitle(f"{pair.name} ({pair.family}, {pair.tag})", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)


def time_figure(scores: Sequence[PairScore], methods: Sequence[str], path: Path) -> None:
    """Wall time per pair against the number of reference objects, one series per method."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import ScalarFormatter

    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    for i, name in enumerate(methods):
        mine = [s for s in scores if s.method == name]
        if not mine:
            continue
        x = np.array([s.reference_objects for s in mine], float)
        y = np.array([s.time_s for s in mine])
        ax.scatter(x + (i - len(methods) / 2) * 0.08, y, s=8, label=name,
                   marker="os^vDP<>"[i % 8])
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.set_xlabel("objects in the reference scene")
    ax.set_ylabel("wall time per pair (s)")
    ax.legend(fontsize=6, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)

