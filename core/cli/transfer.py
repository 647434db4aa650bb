"""The transfer verbs of the command line: ``transfer-objects`` and ``transfer-path`` (docs/formats.md §5-6).

``core.cli`` adds these parsers and dispatches to the ``cmd_*`` functions; a
``BadInput`` raised here becomes exit code 2 and one line on stderr there.
Beyond the contract, both verbs take optional extras: ``transfer-objects
--target`` (which props rest on something in the target; without it every
prop is treated as resting) and ``transfer-path --preset/--seed`` (for the
maps estimated per ``--roi`` group).
"""
from __future__ import annotations

import argparse

import numpy as np

from .. import (
    AGENT_HEIGHT,
    AGENT_RADIUS,
    DEFAULT_MODE,
    MODES,
    SEED,
    Agent,
    Estimator,
    FeatureCache,
    Region,
    Scene,
    agent_path_from_json,
    load_preset,
    parse_id_list,
    path_to_json,
    place_objects,
    placements_to_json,
    props_from_json,
    read_json,
    read_scene,
    require_near_region,
    resolve_ids,
    select_map,
    transfer_path,
    transfer_path_by_map,
    write_json_atomic,
)
from .estimator_options import add_estimator_arguments, feature_cache, field_backend

TOP_K_PER_REGION = 5  # supplement B.1: the top-5 maps of each region enter the combination


def cmd_transfer_objects(args: argparse.Namespace) -> int:
    scene_map = select_map(args.result, args.map_index)
    reference = read_scene(args.reference)
    props = props_from_json(read_json(args.objects), args.objects)
    target = read_scene(args.target) if args.target else None
    write_json_atomic(args.out, placements_to_json(place_objects(scene_map, reference, props, target)))
    return 0


def target_region(target: Scene, ids: list[str], maps: tuple = ()) -> Region:
    """The region of interest made of the target objects ``ids``, with its maps."""
    return Region(",".join(ids), np.concatenate([target.get(i).points for i in ids]), maps)


def estimated_regions(target: Scene, reference: Scene, groups: list[list[str]], preset: str | None,
                      seed: int, cache: FeatureCache | None = None, backend: str = "numpy") -> list[Region]:
    """One region per group of target ids, with its top maps in the reference (none: unmappable)."""
    estimator = Estimator(load_preset(preset), backend=backend, feature_cache=cache)
    return [target_region(target, ids, tuple(estimator.estimate(target, reference, ids, top_k=TOP_K_PER_REGION,
                                                                seed=seed).maps)) for ids in groups]


def cmd_transfer_path(args: argparse.Namespace) -> int:
    agent = Agent(radius=args.agent_radius, height=args.agent_height)
    seed = SEED.check(args.seed)
    target = read_scene(args.target)
    reference = read_scene(args.reference)
    path = agent_path_from_json(read_json(args.path), args.path)
    if args.result:
        result = transfer_path_by_map(path, target, reference, select_map(args.result, args.map_index),
                                      args.mode, agent, seed)
    else:
        groups = [resolve_ids(target, parse_id_list(text), args.target) for text in args.roi]
        require_near_region(path, [target_region(target, ids) for ids in groups])  # before estimating
        regions = estimated_regions(target, reference, groups, args.preset, seed, feature_cache(args),
                                    field_backend(args))
        result = transfer_path(path, reference, regions, args.mode, agent, seed=seed, target=target)
    write_json_atomic(args.out, path_to_json(result))
    return 0


def add_transfer_parsers(subparsers: argparse._SubParsersAction) -> None:
    """Register ``transfer-objects`` and ``transfer-path`` on the main parser's subparsers."""
    p = subparsers.add_parser("transfer-objects", help="move props with a found map (docs/formats.md §5)")
    p.add_argument("--result", required=True)
    p.add_argument("--map-index", type=int, default=0)
    p.add_argument("--reference", required=True)
    p.add_argument("--objects", required=True)
    p.add_argument("--target", default=None, help="the target scene: only props resting there are snapped")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_transfer_objects)

    p = subparsers.add_parser("transfer-path", help="move an agent's path (docs/formats.md §6)")
    p.add_argument("--target", required=True)
    p.add_argument("--reference", required=True)
    p.add_argument("--path", required=True)
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--result")
    source.add_argument("--roi", action="append",
                        help="object ids of one region, comma-separated; repeat for several regions")
    p.add_argument("--map-index", type=int, default=0)
    p.add_argument("--mode", choices=MODES, default=DEFAULT_MODE,
                   help=f"'direct' maps every point, 'planned' walks around obstacles (default: {DEFAULT_MODE})")
    p.add_argument("--agent-radius", type=float, default=AGENT_RADIUS.default,
                   help=f"metres, {AGENT_RADIUS.minimum} to {AGENT_RADIUS.maximum}")
    p.add_argument("--agent-height", type=float, default=AGENT_HEIGHT.default,
                   help=f"metres, {AGENT_HEIGHT.minimum} to {AGENT_HEIGHT.maximum}")
    p.add_argument("--preset", default=None)
    p.add_argument("--seed", type=int, default=SEED.default)
    p.add_argument("--out", required=True)
    add_estimator_arguments(p)
    p.set_defaults(func=cmd_transfer_path)
