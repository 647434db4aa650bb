"""The options of the verbs that estimate maps (docs/formats.md §2): feature cache, field backend.

With ``--cache-dir`` the keypoint features of the scenes are read from and
written to that folder (``FeatureCache``), so a room seen by an earlier call
costs a file read instead of the descriptor field; ``--cache-limit-mb`` bounds
the folder (least recently used files go first). ``--field-backend torch``
evaluates a network field in torch where it is installed (the hand-crafted
field of the default preset has numpy alone and ignores it; the same
network; its values agree with numpy's to float rounding, so the maps of the
two backends can differ by micrometres): numpy, the default, is what every
front-end uses unless asked, so that one input gives one output everywhere.
"""
from __future__ import annotations

import argparse

from .. import BadInput, FeatureCache, torch_available

DEFAULT_LIMIT_MB = 1024
FIELD_BACKENDS = ("numpy", "torch")


def add_estimator_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cache-dir", default=None,
                        help="folder of the persistent feature cache (created when missing)")
    parser.add_argument("--cache-limit-mb", type=float, default=DEFAULT_LIMIT_MB,
                        help=f"size limit of the cache folder in MB (default {DEFAULT_LIMIT_MB})")
    parser.add_argument("--field-backend", choices=FIELD_BACKENDS, default="numpy",
                        help="where a network field runs (default numpy; torch where installed); "
                             "the default preset's hand-crafted field runs in numpy alone")


def feature_cache(args: argparse.Namespace) -> FeatureCache | None:
    """The cache the arguments ask for, or None without ``--cache-dir``."""
    if args.cache_dir is None:
        return None
    return FeatureCache.at(args.cache_dir, int(args.cache_limit_mb * 2**20))


def field_backend(args: argparse.Namespace) -> str:
    """The backend the arguments ask for; torch without torch installed is bad input."""
    if args.field_backend == "torch" and not torch_available():
        raise BadInput("--field-backend torch: torch is not installed (pip install torch==2.13.0)")
    return args.field_backend
