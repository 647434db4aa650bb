"""Scene analogy estimator (neural contextual scene maps, ICCV 2025), free of bpy.

The pipeline, one subpackage per stage (see README.md in this folder):

- ``scene``: the scene model, labels, surface sampling, keypoints (paper §3.1);
- ``field``: the context descriptor field D(q) (§3.2, Eq. 1);
- ``mapping``: the scene map F and its coarse-to-fine estimation (§3.3, Eq. 3-6);
- ``transfer``: object placement and trajectory transfer (§4.2);
- ``cli``: ``python -m core`` (the formats are in ``docs/formats.md``);
- ``batch``: manifests of many jobs, shards, resumable runs in processes.

Apart from them, and never shipped in the extension: ``data`` (training and
evaluation rooms), ``train``, ``evaluate`` and ``bench``.

This module is the public API: the Blender layer and the command line import
only the names below, never a module path.
"""
from .batch.manifest import Shard, outputs_current
from .batch.pool import (
                          FAILED,
                          SKIPPED,
                          JobOutcome,
                          manifest_report,
                          outcome_line,
                          run_in_threads,
)
from .errors import BadInput
from .estimator import Cancelled, Estimate, Estimator, estimate_to_json, select_map
from .field.descriptor import torch_available
from .field.feature_cache import FeatureCache
from .geometry.rigid import rotation_z, transform_points
from .jsonio import read_json, write_json_atomic
from .mapping.places import (
                          ALL_MAPS,
                          Conflict,
                          claim_conflicts,
                          claimed_objects,
                          distinct_places,
                          parse_map_selection,
                          require_distinct_places,
                          resolve_map_selection,
)
from .mapping.scenemap import SceneMap, scene_map_from_json
from .options import AGENT_HEIGHT, AGENT_RADIUS, SEED, SURFACE_SAMPLES, TOP_K
from .preset import DEFAULT_PRESET, Preset, available_presets, load_preset
from .scene.assets import ASSETS, OBJECTS, Asset, Node, every_object_alone, group_assets
from .scene.labels import (
                          OTHER,
                          VOCABULARY,
                          labels_json,
                          normalise_label,
                          normalise_text,
                          unknown_label_warnings,
)
from .scene.sampling import (
                          derive_corners,
                          fan_triangles,
                          sample_surface,
                          triangle_areas,
)
from .scene.scene import (
                          Scene,
                          SceneObject,
                          check_scene,
                          parse_id_list,
                          point_array,
                          read_scene,
                          resolve_ids,
                          write_scene,
)
from .transfer.placement import (
                          Placement,
                          Prop,
                          moved_points,
                          place_objects,
                          place_objects_by_maps,
                          placements_to_json,
                          props_from_json,
)
from .transfer.trajectory import (
                          DEFAULT_MODE,
                          MODES,
                          Agent,
                          AgentPath,
                          Region,
                          TransferredPath,
                          agent_path_from_json,
                          path_headings,
                          path_to_json,
                          require_near_region,
                          transfer_path,
                          transfer_path_by_map,
)

__all__ = [
    "Shard", "outputs_current", "FAILED", "SKIPPED", "JobOutcome", "manifest_report", "outcome_line",
    "run_in_threads",
    "BadInput", "Cancelled", "Estimate", "Estimator", "estimate_to_json", "select_map", "FeatureCache",
    "torch_available",
    "rotation_z", "transform_points",
    "read_json", "write_json_atomic", "SceneMap", "scene_map_from_json",
    "AGENT_HEIGHT", "AGENT_RADIUS", "SEED", "SURFACE_SAMPLES", "TOP_K",
    "ALL_MAPS", "Conflict", "claim_conflicts", "claimed_objects", "distinct_places", "parse_map_selection",
    "require_distinct_places", "resolve_map_selection",
    "DEFAULT_PRESET", "Preset", "available_presets", "load_preset",
    "ASSETS", "OBJECTS", "Asset", "Node", "every_object_alone", "group_assets",
    "OTHER", "VOCABULARY", "labels_json", "normalise_label", "normalise_text", "unknown_label_warnings",
    "derive_corners", "fan_triangles", "sample_surface", "triangle_areas",
    "Scene", "SceneObject", "check_scene", "parse_id_list", "point_array", "read_scene", "resolve_ids",
    "write_scene",
    "Placement", "Prop", "moved_points", "place_objects", "place_objects_by_maps", "placements_to_json",
    "props_from_json",
    "DEFAULT_MODE", "MODES", "Agent", "AgentPath", "Region", "TransferredPath", "agent_path_from_json", "path_headings",
    "path_to_json", "require_near_region", "transfer_path", "transfer_path_by_map",
]
