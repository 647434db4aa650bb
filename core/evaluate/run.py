"""``python -m core.evaluate``: the paper's evaluation (§4.1, supplement C.3-C.4) on our rooms.

Builds the evaluation pairs from the held-out test rooms (procedural pairs by
the paper's recipe, group-level pairs, the hard set), runs every method of
``evaluation.methods`` through the same harness and writes, under ``--out``:

- ``evaluation.md``: Table 1 layout per pair set (rows: methods; columns:
  PCP, bijectivity PCP, Chamfer accuracy at both thresholds, median time per
  pair), the hard set by variation and the symmetry-lenient PCP;
- ``evaluation.json``: the same tables, the configuration and every
  (method, pair) record;
- ``figures/*.png``: top-down views of a few pairs and the time against the
  reference size.

Everything is seeded (``--seed``); only the wall times vary between runs.
``--quick`` is a smoke run with a handful of pairs.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Sequence, TextIO

import numpy as np

from .. import folders
from ..data.datasets import load_rooms
from ..data.shapes import ShapeLibrary
from ..errors import BadInput
from ..jsonio import write_json_atomic
from ..preset import load_preset
from ..scene.scene import Scene
from .harness import (
    NamedMethod,
    PairScore,
    ReferenceScore,
    placement_reference,
    score_pair,
)
from .methods import FIELD_ROWS, METHOD_KEYS, build_methods, parse_method_keys
from .pairs import HARD_TAGS, LibraryReshape, PairRecipe, ScenePair, build_pairs
from .report import json_report, markdown_report, pair_figure, time_figure

# Pairs per tag. The full run fits the 30-minute budget on a 2-core machine.
# Group-level pairs as many as the hard set (100 with a common group, 1 in 6
# without): a pair moves Bi-PCP by 1 / |pairs|, and on 20 pairs the draw alone
# moved both ours and the rigid matcher by more than the gap between them
# (test rooms, six further draws of 40: 0.78-0.95 and 0.81-0.97).
FULL_COUNTS: dict[str, int] = {"paper": 40, "common": 100, "none": 20,
                               **{t: 20 for t in HARD_TAGS}}
QUICK_COUNTS: dict[str, int] = {"paper": 3, "common": 2, "none": 1, **{t: 1 for t in HARD_TAGS}}
# Validation pairs on which the other fields' validity thresholds are calibrated.
CALIBRATION_COUNTS: dict[str, int] = {"paper": 8, "common": 4, "none": 2, "deform": 2, "decoy": 2,
                                      "partial": 2, "near-miss": 4}
QUICK_CALIBRATION: dict[str, int] = {"paper": 4, "common": 1, "none": 1, "near-miss": 2}
FIGURE_TAGS = ("paper", "deform", "decoy", "partial", "naming")
FIGURE_METHODS = ("Rigid label matcher", "3D point feature field (hand-crafted)",
                  "Ours, trained network field", "Ours")


def calibration_pairs(library: ShapeLibrary, cache_dir: Path | None, seed: int,
                      counts: dict[str, int] = CALIBRATION_COUNTS) -> list[ScenePair]:
    """The validation-room pairs on which validity thresholds are calibrated (never the
    held-out test rooms): the evaluation's other fields, ``tools/calibrate_preset.py`` and
    ``tools/bundle_model.py``."""
    return build_pairs(load_rooms("val", cache_dir), LibraryReshape(library), counts, seed)


def evaluate(pairs: Sequence[ScenePair], methods: Sequence[NamedMethod], seed: int,
             log: TextIO | None = None) -> list[PairScore]:
    """Every method on every pair; one progress line per method."""
    scores: list[PairScore] = []
    for named in methods:
        started = time.perf_counter()
        for pair in pairs:
            scores.append(score_pair(named, pair, seed=seed))
        if log is not None:
            print(f"[evaluate] {named.name}: {len(pairs)} pairs in "
                  f"{time.perf_counter() - started:.1f} s", file=log, flush=True)
    return scores


def write_results(out: Path, pairs: Sequence[ScenePair], scores: Sequence[PairScore],
                  methods: Sequence[NamedMethod], config: dict, command: str,
                  references: Sequence[ReferenceScore] = ()) -> list[Path]:
    """The markdown table, the JSON and the figures; returns the files written."""
    figures_dir = out / "figures"
    figures_dir.mkdir(parents=True, exist_ok=True)
    names = [m.name for m in methods]
    written: list[Path] = []
    shown = [n for n in FIGURE_METHODS if n in names] or names[-1:]
    for tag in FIGURE_TAGS:
        pair = next((p for p in pairs if p.tag == tag), None)
        if pair is None:
            continue
        path = figures_dir / f"pair_{pair.name}.png"
        pair_figure(pair, [s for n in shown for s in scores if s.pair == pair.name
                           and s.method == n], path)
        written.append(path)
    time_path = figures_dir / "time_vs_reference_size.png"
    time_figure(scores, names, time_path)
    written.append(time_path)
    notes = [f"{m.name}: {m.note}" for m in methods if m.note] + config["notes"]
    header = "\n".join([
        "# Scene analogy evaluation (paper Table 1 layout)", "",
        f"Regenerate: `{command}` (seed {config['seed']}; only wall times vary).",
        f"Rooms: {config['rooms']}. Pairs: "
        + ", ".join(f"{k} {v}" for k, v in config["pairs_built"].items()) + ".",
        f"Machine: {config['machine']}; total wall time {config['wall_time_s']:.0f} s.", ""])
    md = markdown_report(scores, names, header, notes,
                         [str(p.relative_to(out)) for p in written], references)
    md_path = out / "evaluation.md"
    md_path.write_text(md, encoding="utf-8")
    json_path = out / "evaluation.json"
    write_json_atomic(json_path, json_report(scores, names, config, references))
    return [md_path, json_path, *written]


def run(rooms: Sequence[Scene], library: ShapeLibrary, counts: dict[str, int],
        methods: Sequence[NamedMethod], seed: int, out: Path, command: str,
        rooms_note: str, log: TextIO | None = None) -> list[Path]:
    """Pairs -> scores -> results; the whole regeneration, seeded."""
    started = time.perf_counter()
    recipe = PairRecipe()
    pairs = build_pairs(rooms, LibraryReshape(library), counts, seed, recipe)
    if log is not None:
        print(f"[evaluate] {len(pairs)} pairs built in {time.perf_counter() - started:.1f} s",
              file=log, flush=True)
    scores = evaluate(pairs, methods, seed, log)
    references = [r for r in map(placement_reference, pairs) if r is not None]
    built = {tag: sum(p.tag == tag for p in pairs) for tag in counts}
    points = sorted({int(np.sum(p.eval_owner == k)) for p in pairs for k in range(len(p.roi_ids))})
    config = {
        "seed": seed, "counts_requested": dict(counts), "pairs_built": built,
        "rooms": rooms_note, "methods": [{"name": m.name, "note": m.note} for m in methods],
        "recipe": asdict(recipe),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        "wall_time_s": time.perf_counter() - started,
        "notes": [
            "PCP / symmetric PCP over RoI objects with a counterpart; a missing map scores 0.",
            "Bi-PCP: the same method re-run with the scenes swapped, RoI = the ground-truth "
            "matched reference objects; mappable pairs only.",
            "Lenient Bi-PCP (beside Bi-PCP, never instead): a round trip also counts where it "
            "lands on the same place of an identical instance of its object in the same room "
            "(same label, canonical box extents within 3 cm or 3 %), under any box symmetry: "
            "a group taken from a room with several copies of it has that many valid inverses.",
            "Chamfer accuracy: mean over RoI objects of the two-sided Chamfer distance divided "
            "by its number of terms (metres) between F(P_i) and the reference object nearest "
            "its centroid, which must carry the same label; pairs without a common group score "
            "1 exactly when the method returns 'unmappable'.",
            f"Evaluation points per RoI object: {points[0]}-{points[-1]} (400 FPS points, or all "
            "of an object's points when it carries fewer)." if points else "",
            "Median time: wall time of one forward estimate (the inverse for Bi-PCP excluded).",
            "Hard set: deform = members moved 0.2-0.4 m and turned 15-30 deg each; decoy = a "
            "copy of the group on open floor, the true group keeps its neighbours; partial = one "
            "member missing or an extra same-label object beside the group; naming = reference "
            "labels as people write them; near-miss = one member left, no other object of the "
            "group's labels (must be unmappable).",
            "Chamfer accuracy is group-level: landing on a same-label copy (a decoy) counts as a "
            "hit; PCP tells the true group from the copy.",
            "Yardstick (italic row): every RoI point sent to the same place of its ground-truth "
            "counterpart's canonical box frame (the counterpart's nearest point there). It knows "
            "the matches and box frames, so it is not a method; it is what a perfect "
            "object-level placement scores, because the pseudo ground truth pairs two different "
            "shapes one-to-one (Hungarian) and so sends some points farther than alpha from "
            "their canonical place. Its pairs column counts the pairs with point ground truth: "
            "the methods' PCP columns average the same pairs.",
        ],
    }
    config["notes"] = [n for n in config["notes"] if n]
    return write_results(out, pairs, scores, methods, config, command, references)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m core.evaluate", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(folders.RESULTS), help="output folder")
    parser.add_argument("--cache", default=str(folders.CACHE),
                        help="prepared data (python -m core.data)")
    parser.add_argument("--preset", default=None, help="preset of 'Ours' (default: the bundled one)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="a smoke run with a handful of pairs")
    parser.add_argument("--methods", default=",".join(METHOD_KEYS),
                        help=f"comma-separated subset of {','.join(METHOD_KEYS)}")
    args = parser.parse_args(argv)
    try:
        keys = parse_method_keys(args.methods)
        preset = load_preset(args.preset)
        cache = Path(args.cache)
        cache_dir = cache if cache.exists() else None
        library = ShapeLibrary.load(cache_dir) if cache_dir else ShapeLibrary.primitives()
        calibration = (calibration_pairs(library, cache_dir, args.seed + 1,
                                         QUICK_CALIBRATION if args.quick else CALIBRATION_COUNTS)
                       if set(FIELD_ROWS) & set(keys) else [])
        methods = build_methods(preset, keys, calibration)
        rooms = load_rooms("test", cache_dir)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        command = "python -m core.evaluate" + (" --quick" if args.quick else "") + \
            (f" --seed {args.seed}" if args.seed else "")
        written = run(rooms, library, QUICK_COUNTS if args.quick else FULL_COUNTS, methods,
                      args.seed, out, command, f"{len(rooms)} held-out test rooms", sys.stderr)
    except BadInput as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0
