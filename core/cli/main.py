"""Command line of the estimator, exactly as docs/formats.md §2-6 specifies.

``python -m core estimate | apply | labels | transfer-objects | transfer-path | batch``.
Exit codes: 0 success (mapped or not), 2 bad input (one line on stderr naming
the file, the object and the problem), 1 internal failure (one line, no output).
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

import numpy as np

from .. import (
    SEED,
    TOP_K,
    BadInput,
    Estimator,
    estimate_to_json,
    labels_json,
    load_preset,
    parse_id_list,
    point_array,
    read_json,
    read_scene,
    select_map,
    write_json_atomic,
)
from .batch import add_batch_parser
from .estimator_options import add_estimator_arguments, feature_cache, field_backend
from .transfer import add_transfer_parsers


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one BadInput line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise BadInput(f"{self.prog}: {message}")


def cmd_estimate(args: argparse.Namespace) -> int:
    TOP_K.check(args.top_k)
    SEED.check(args.seed)
    target = read_scene(args.target)
    reference = read_scene(args.reference)
    preset = load_preset(args.preset)
    est = Estimator(preset, backend=field_backend(args), feature_cache=feature_cache(args)).estimate(
        target, reference, parse_id_list(args.roi), top_k=args.top_k, seed=args.seed,
        places=args.places)
    write_json_atomic(args.out, estimate_to_json(est, args.target, args.reference,
                                                 seed=args.seed, preset=preset.name))
    return 0


def read_points_file(path: str) -> np.ndarray:
    data = read_json(path)
    if not isinstance(data, dict) or "points" not in data:
        raise BadInput(f"{path}: expected an object with a 'points' list")
    return point_array(data["points"], path, None, "points", allow_empty=True)


def cmd_apply(args: argparse.Namespace) -> int:
    scene_map = select_map(args.result, args.map_index)
    points = read_points_file(args.points)
    write_json_atomic(args.out, {"points": scene_map.apply(points).tolist()})
    return 0


def cmd_labels(args: argparse.Namespace) -> int:
    print(json.dumps(labels_json(), indent=1))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m core", description="Scene analogies (neural contextual scene maps).")
    sub = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    p = sub.add_parser("estimate", help="find scene analogies (docs/formats.md §2)")
    p.add_argument("--target", required=True)
    p.add_argument("--reference", required=True)
    p.add_argument("--roi", required=True, help="object ids, comma-separated ('\\,' for a comma)")
    p.add_argument("--top-k", type=int, default=TOP_K.default,
                   help=f"distinct maps, best first ({TOP_K.minimum} to {TOP_K.maximum})")
    p.add_argument("--places", action="store_true",
                   help="every analogous place: up to --top-k maps, no reference object claimed twice")
    p.add_argument("--preset", default=None)
    p.add_argument("--seed", type=int, default=SEED.default)
    p.add_argument("--out", required=True)
    add_estimator_arguments(p)
    p.set_defaults(func=cmd_estimate)
    p = sub.add_parser("apply", help="evaluate a found map at points (docs/formats.md §3)")
    p.add_argument("--result", required=True)
    p.add_argument("--map-index", type=int, default=0)
    p.add_argument("--points", required=True)
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_apply)
    p = sub.add_parser("labels", help="print the label vocabulary (docs/formats.md §4)")
    p.set_defaults(func=cmd_labels)
    add_transfer_parsers(sub)
    add_batch_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except BadInput as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 1
    except Exception as exc:  # internal failure: one line, never a traceback
        print(f"internal error: {exc.__class__.__name__}: {exc}", file=sys.stderr)
        return 1
