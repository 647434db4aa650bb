"""An agent's motion as animators make it, read and written on Blender 4.2 through 5.3.

What moves an agent (``agent_motion``):

- its own location/rotation keyframes: the path is sampled at those keys, and
  the transferred agent gets keys at the same frames with the same
  interpolation and handle types, so it eases the way the source does;
- an armature whose root bone carries the keys (the rig stays put, the root
  bone walks): the same, for that bone;
- anything else (an animated parent, a Follow Path constraint on a curve, other
  constraints, drivers): the world pose is sampled at every frame of the
  animation's range (``frame_set``, so the depsgraph evaluates whatever drives
  it) and written as linear keys, which reproduce the sampled motion.

F-curves are read, made and removed through ``compat`` (the legacy action API
before 4.4, layered actions from 4.4; 5.0 removed ``Action.fcurves``). Keys
are written in bulk: ``keyframe_points.add(n)`` and one ``foreach_set`` per
F-curve and attribute, instead of one ``keyframe_insert`` per key.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import bpy
import numpy as np
from mathutils import Matrix

from ..core import BadInput
from .compat import (  # noqa: F401 - LAYERED_ACTIONS, id_fcurves: re-exported for callers and tests
    LAYERED_ACTIONS,
    assign_action,
    id_fcurves,
    new_fcurve,
    object_fcurves,
    remove_fcurve,
)
from .units import metres_per_unit, scaling

LOCATION_PATHS = frozenset({"location", "delta_location"})
ROTATION_PATHS = frozenset({"rotation_euler", "rotation_quaternion", "rotation_axis_angle",
                            "delta_rotation_euler", "delta_rotation_quaternion"})
TRANSFORM_PATHS = LOCATION_PATHS | ROTATION_PATHS
MAX_SAMPLED_FRAMES = 1000            # frames sampled when the motion is not keyed on the agent itself
STILL = 1e-4                         # metres: a path that moves less never moved


@dataclass(frozen=True)
class KeyStyle:
    """How one key interpolates towards the next: Blender's enum identifiers."""

    interpolation: str = "LINEAR"
    handle_left: str = "AUTO_CLAMPED"
    handle_right: str = "AUTO_CLAMPED"
    easing: str = "AUTO"


@dataclass(frozen=True)
class Motion:
    """What to sample for an agent: frames, the bone that moves it (None: the object), each key's style."""

    frames: np.ndarray
    bone: str | None
    styles: tuple[KeyStyle, ...]


@dataclass(frozen=True)
class SampledPath:
    """The mover's world pose at the frames: origins (N, 3) and rotations (N, 3, 3); at the first frame
    also its scale (3,) and the object's world matrix (4, 4) (the rig's, when a bone moves it)."""

    frames: np.ndarray
    origins: np.ndarray
    rotations: np.ndarray
    scale: np.ndarray
    object_matrix: np.ndarray

    def rescaled(self, factor: float) -> "SampledPath":
        """The same motion with lengths times ``factor`` (another length unit, ``units``)."""
        return replace(self, origins=self.origins * factor, scale=self.scale * factor,
                       object_matrix=scaling(factor) @ self.object_matrix)


# ----------------------------------------------------------------------------------------
# reading motion
# ----------------------------------------------------------------------------------------

def _key_frames(fcurves) -> np.ndarray:
    frames = []
    for fc in fcurves:
        co = np.empty(len(fc.keyframe_points) * 2)
        fc.keyframe_points.foreach_get("co", co)
        frames.append(co[0::2])
    return np.unique(np.concatenate(frames)) if frames else np.zeros(0)


def _is_transform(path: str, bone: str | None) -> bool:
    prefix = f'pose.bones["{bone}"].' if bone is not None else ""
    return path.startswith(prefix) and path[len(prefix):] in TRANSFORM_PATHS


def transform_key_frames(obj: bpy.types.Object, bone: str | None = None) -> np.ndarray:
    """Sorted distinct frames holding a location or rotation key of ``obj`` (or of its pose bone ``bone``)."""
    return _key_frames([fc for fc in object_fcurves(obj) if _is_transform(fc.data_path, bone)])


def _root_bone(obj: bpy.types.Object) -> str | None:
    """The keyed parentless pose bone that carries an armature's location keys, if any."""
    if obj.type != "ARMATURE":
        return None
    for bone in obj.pose.bones:
        prefix = f'pose.bones["{bone.name}"].location'
        if bone.parent is None and any(fc.data_path == prefix for fc in object_fcurves(obj)):
            return bone.name
    return None


def _drivers_of_motion(obj: bpy.types.Object) -> list[bpy.types.ID]:
    """Everything whose animation may move ``obj``: ancestors, constraint targets and their data."""
    found: list[bpy.types.ID] = []
    parent = obj.parent
    while parent is not None:
        found.append(parent)
        parent = parent.parent
    for constraint in obj.constraints:
        target = getattr(constraint, "target", None)
        if constraint.enabled and constraint.influence > 0 and target is not None:
            found.append(target)
            if target.data is not None:
                found.append(target.data)
    return found


def _styles(fcurves, frames: np.ndarray) -> tuple[KeyStyle, ...]:
    """Each frame's key style, from the first location (else rotation) F-curve keyed there."""
    ordered = sorted(fcurves, key=lambda fc: (fc.data_path.rsplit(".", 1)[-1] not in LOCATION_PATHS,
                                              fc.data_path, fc.array_index))
    styles = []
    for frame in frames:
        key = next((k for fc in ordered for k in fc.keyframe_points if abs(k.co[0] - frame) < 1e-6), None)
        styles.append(KeyStyle(key.interpolation, key.handle_left_type, key.handle_right_type, key.easing)
                      if key is not None else KeyStyle())
    return tuple(styles)


def _animation_range(scene: bpy.types.Scene, owners: list[bpy.types.ID]) -> np.ndarray:
    """Every frame (at most ``MAX_SAMPLED_FRAMES``) over the keyed range of ``owners``, else the scene's."""
    keys = np.concatenate([_key_frames(id_fcurves(o)) for o in owners] + [np.zeros(0)])
    start, end = (keys.min(), keys.max()) if len(keys) > 1 and keys.max() > keys.min() else \
        (scene.frame_start, scene.frame_end)
    step = max(1.0, np.ceil((end - start) / (MAX_SAMPLED_FRAMES - 1)))
    return np.unique(np.append(np.arange(start, end, step), end)).astype(np.float64)


def agent_motion(scene: bpy.types.Scene, obj: bpy.types.Object) -> Motion:
    """What animates ``obj`` and at which frames to sample it (module docstring)."""
    movers = _drivers_of_motion(obj)
    from_outside = any(id_fcurves(o) for o in movers) or any(c.enabled and c.influence > 0 for c in obj.constraints)
    bone = _root_bone(obj)
    keyed = transform_key_frames(obj, bone)
    object_keys = transform_key_frames(obj) if bone is not None else np.zeros(0)
    if not from_outside and len(keyed) >= 2 and len(object_keys) == 0:
        fcurves = [fc for fc in object_fcurves(obj) if _is_transform(fc.data_path, bone)]
        return Motion(keyed, bone, _styles(fcurves, keyed))
    frames = _animation_range(scene, [obj, *movers])
    return Motion(frames, bone, tuple(KeyStyle() for _ in frames))


def _unit_columns(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    scale = np.linalg.norm(matrix[:3, :3], axis=0)
    return matrix[:3, :3] / scale, scale


def mover_matrix(obj: bpy.types.Object, bone: str | None) -> np.ndarray:
    """The world matrix of the object, or of its pose bone ``bone``."""
    world = np.array(obj.matrix_world, dtype=np.float64)
    return world if bone is None else world @ np.array(obj.pose.bones[bone].matrix, dtype=np.float64)


def sample_world_poses(scene: bpy.types.Scene, obj: bpy.types.Object, motion: Motion) -> SampledPath:
    """World origin and rotation of the mover at each frame (parents, constraints and drivers included).

    Raises ``BadInput`` when the mover stays where it is over all the frames.
    """
    current = (scene.frame_current, scene.frame_subframe)
    frames = motion.frames
    origins = np.empty((len(frames), 3))
    rotations = np.empty((len(frames), 3, 3))
    scale, object_matrix = np.ones(3), np.eye(4)
    try:
        for i, frame in enumerate(frames):
            whole = int(np.floor(frame))
            scene.frame_set(whole, subframe=float(frame - whole))
            matrix = mover_matrix(obj, motion.bone)
            origins[i] = matrix[:3, 3]
            rotations[i], frame_scale = _unit_columns(matrix)
            if i == 0:
                scale, object_matrix = frame_scale, np.array(obj.matrix_world, dtype=np.float64)
    finally:
        scene.frame_set(current[0], subframe=current[1])
    if len(frames) < 2 or np.ptp(origins, axis=0).max() * metres_per_unit(scene) < STILL:
        raise BadInput(f"'{obj.name}' does not move: give it location keys, an animated parent or a path "
                       "to follow")
    return SampledPath(np.asarray(frames, dtype=np.float64), origins, rotations, scale, object_matrix)


# ----------------------------------------------------------------------------------------
# writing motion
# ----------------------------------------------------------------------------------------

def _enum_values(struct: bpy.types.bpy_struct, prop: str, identifiers: list[str]) -> np.ndarray:
    items = struct.bl_rna.properties[prop].enum_items
    return np.array([items[i].value for i in identifiers], dtype=np.int32)


def write_keys(fcurve: bpy.types.FCurve, frames: np.ndarray, values: np.ndarray,
               styles: tuple[KeyStyle, ...]) -> None:
    """All keys of one F-curve in bulk, each with its style; automatic handles recalculated."""
    points = fcurve.keyframe_points
    points.add(len(frames))
    points.foreach_set("co", np.column_stack([frames, values]).ravel().astype(np.float32))
    keyframe = bpy.types.Keyframe
    for prop, pick in (("interpolation", lambda s: s.interpolation), ("handle_left_type", lambda s: s.handle_left),
                       ("handle_right_type", lambda s: s.handle_right), ("easing", lambda s: s.easing)):
        points.foreach_set(prop, _enum_values(keyframe, prop, [pick(s) for s in styles]))
    fcurve.update()


def _rotation_values(rotations: np.ndarray, mode: str) -> np.ndarray:
    """Rotations as Euler angles in ``mode`` (each compatible with the previous) or quaternions (sign-continuous)."""
    out = []
    previous = None
    for r in rotations:
        matrix = Matrix(r.tolist())
        if mode == "QUATERNION":
            value = matrix.to_quaternion()
            if previous is not None:
                value.make_compatible(previous)
        else:
            value = matrix.to_euler(mode) if previous is None else matrix.to_euler(mode, previous)
        out.append(value[:])
        previous = value
    return np.array(out)


def clear_transform_keys(obj: bpy.types.Object, bone: str | None = None) -> None:
    """Remove the location/rotation F-curves of ``obj`` (or of its pose bone), and an object's
    constraint F-curves (its duplicates have no constraints)."""
    for fc in object_fcurves(obj):
        if _is_transform(fc.data_path, bone) or (bone is None and fc.data_path.startswith("constraints[")):
            remove_fcurve(obj, fc)


def key_transform(obj: bpy.types.Object, frames: np.ndarray, locations: np.ndarray, rotations: np.ndarray,
                  styles: tuple[KeyStyle, ...], bone: str | None = None) -> None:
    """Replace the location/rotation keys of ``obj`` (or of its pose bone ``bone``) in its action.

    The action must be ``obj``'s own; other F-curves (scale, custom properties,
    the other bones) stay. Rotations are (N, 3, 3) matrices, written in the
    object's (bone's) rotation mode, axis-angle as quaternions.
    """
    target = obj if bone is None else obj.pose.bones[bone]
    if target.rotation_mode == "AXIS_ANGLE":
        target.rotation_mode = "QUATERNION"
    clear_transform_keys(obj, bone)
    mode = target.rotation_mode
    prefix = f'pose.bones["{bone}"].' if bone is not None else ""
    rotation_path = "rotation_quaternion" if mode == "QUATERNION" else "rotation_euler"
    rotation = _rotation_values(rotations, mode)
    group = bone or "Object Transforms"
    for path, values in ((prefix + "location", locations), (prefix + rotation_path, rotation)):
        for axis in range(values.shape[1]):
            write_keys(new_fcurve(obj, path, axis, group), frames, values[:, axis], styles)
