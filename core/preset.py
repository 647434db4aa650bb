"""Parameter presets (``presets/*.json``): the field weights to use and the map-estimation settings.

Field names follow the paper's symbols where it has them (K_coarse, rho_valid,
lambda of the TPS fit); values recorded in a preset are what the estimator
uses, so presets are the single place where the method is tuned. A preset
names its descriptor field by kind (``FIELD_KINDS``): a network with its
weight file, or the hand-crafted field, which has none (``field/kinds.py``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import folders
from .errors import BadInput
from .jsonio import read_json

DEFAULT_PRESET = "default"
FIELD_KINDS = ("network", "handcrafted")


@dataclass(frozen=True)
class Preset:
    """All settings of one estimator configuration."""

    name: str
    field_kind: str = "network"         # one of FIELD_KINDS
    field_file: str = ""                # the network's weight file, relative to the presets folder
    description: str = ""
    keypoints_per_object: int = 50      # FPS budget (supplement A.1)
    idw_neighbours: int = 5             # reference field interpolation (method notes)
    idw_softening: float = 0.05         # metres; keeps the interpolation's gradient bounded
    n_yaw: int = 4                      # N_rot (supplement A.2)
    mirrors: bool = True                # N_rfl: with and without an x-mirror
    init_scale_range: tuple[float, float] = (0.67, 1.5)
    k_coarse: int = 30                  # K_coarse
    screen_keypoints_per_object: int = 10  # a large pool is first ranked on this many points per object (0 = off)
    screen_factor: int = 2              # ... keeping this many times K_coarse candidates for the coarse cost
    coarse_max_cost: float = 2.0        # candidates above this coarse cost are dropped
    duplicate_distance: float = 0.1     # candidates whose warped RoI differ less are one
    outlier_distance: float = 2.0       # Hungarian outlier threshold (supplement A.2)
    min_inliers: int = 2                # a map needs this many inlier objects (and over half the RoI)
    host_pruning: bool = True           # drop candidates that cannot get enough inliers before any cost
    align_matched_centroids: bool = True  # re-seat candidates on their matched centroids
    max_refined: int = 6                # candidates refined after outlier rejection
    refine_steps: int = 40              # Adam steps on yaw, translation, per-axis scale
    refine_lr_translation: float = 0.03
    refine_lr_yaw: float = 0.02
    refine_lr_scale: float = 0.01
    refine_height_scale: bool = False   # refine sigma_z too; off: heights keep their scale
    scale_bounds: tuple[float, float] = (0.5, 2.0)
    object_steps: int = 12              # Adam steps on per-object rigid motions (0 = off)
    object_lr_translation: float = 0.02
    object_lr_yaw: float = 0.03
    register_objects: bool = True       # register matched objects onto their counterparts
    register_scale_range: tuple[float, float] = (0.67, 1.5)  # per-axis scale of the box fit
    local_steps: int = 12               # Adam steps on free per-point displacements
    local_lr: float = 0.01
    local_max_displacement: float = 0.5  # metres, free part on top of the per-object motions
    tps_smoothing: float = 0.5          # lambda of Eq. A.2
    surface_weight: float = 2.0         # geometric term per metre (mapping.SurfaceTerm); 0 = off
    surface_cap: float = 1.0            # metres
    context_weight: float = 1.5         # ContextTerm penalty at full mismatch; 0 = off
    context_radius: float = 2.5         # metres from the RoI: the objects that are its context
    context_cap: float = 1.0            # metres: a context object this far off costs in full
    wall_weight: float = 0.5            # WallTerm penalty at full mismatch; 0 = off
    wall_cap: float = 1.0               # metres: farther from a wall is free-standing
    rho_valid: float = 1.0              # validity threshold on the final cost
    tie_tolerance: float = 0.03         # relative cost gap of interchangeable maps that orientation decides
    arrangement_window: float = 0.1     # relative rank gap of near ties the group's arrangement decides; 0 = off
    arrangement_margin: float = 0.005   # metres: how much better the arrangement must fit to decide
    reverse_weight: float = 1.0         # final maps ranked by cost + this x the reverse cost; 0 = off
    joint_window: float = 0.1           # relative rank gap of near ties estimated backwards too; 0 = off
    joint_candidates: int = 3           # at most this many of them (the preferred map included)
    joint_round_trip: float = 0.15      # metres: mean round trip of a consistent inverse
    distinct_distance: float = 0.3      # top-K maps differ by at least this mean distance
    trained: bool = False

    @property
    def field_path(self) -> Path:
        return folders.PRESETS / self.field_file


def available_presets() -> list[str]:
    return sorted(p.stem for p in folders.PRESETS.glob("*.json"))


def preset_from_json(data: Any, source: str) -> Preset:
    if not isinstance(data, dict):
        raise BadInput(f"{source}: a preset must be a JSON object")
    fields = {f.name: f for f in dataclasses.fields(Preset)}
    unknown = sorted(set(data) - set(fields) - {"format", "network"})
    if unknown:
        raise BadInput(f"{source}: unknown preset setting '{unknown[0]}'")
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items() if k in fields}
    try:
        preset = Preset(**values)
    except TypeError as exc:
        raise BadInput(f"{source}: {exc}") from None
    if preset.field_kind not in FIELD_KINDS:
        raise BadInput(f"{source}: unknown field_kind '{preset.field_kind}' "
                       f"(choose from {', '.join(FIELD_KINDS)})")
    if preset.field_kind == "network" and not preset.field_file:
        raise BadInput(f"{source}: a network field needs its weight file (field_file)")
    return preset


def load_preset(name: str | None = None) -> Preset:
    """A bundled preset by name (``None``: the default), or a preset JSON file by path."""
    name = name or DEFAULT_PRESET
    path = Path(name)
    if path.suffix != ".json":
        path = folders.PRESETS / f"{name}.json"
    if not path.is_file():
        raise BadInput(f"--preset: no preset named '{name}' (available: "
                       f"{', '.join(available_presets()) or 'none'})")
    return preset_from_json(read_json(path), str(path))
