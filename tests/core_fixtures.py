"""Helpers shared by the core tests: the CLI as a subprocess, synthetic rooms with a known map."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from core.data.synthetic import (
    RigidMotion,
    box_object,
    desk_group,
    moved_copy,
    random_room,
)
from core.estimator import Estimator
from core.mapping.coarse_to_fine import InterpolatedField, MapProblem
from core.scene.scene import Scene, SceneObject

ROOT = Path(__file__).resolve().parent.parent


def run_core(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``python -m core ...`` in a subprocess, as a user runs it."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "core", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, env=env, timeout=300)


def desk_pair(seed: int = 0, yaw: float = 1.1, mirror: bool = True,
              distractors: int = 6) -> tuple[Scene, Scene, RigidMotion]:
    """Target: a desk group among other furniture. Reference: the room rigidly moved
    (and mirrored), plus distractor objects away from the group."""
    rng = np.random.default_rng(seed)
    group = desk_group((4.0, 4.0), 0.3, rng)
    others = random_room(8, rng, extent=8.0, avoid=[(4.0, 4.0, 2.0)])
    target = Scene(tuple(group + others), None, "target")
    motion = RigidMotion(yaw, np.array([10.0, -3.0, 0.0]), mirror)
    ref = moved_copy(target, motion)
    keep_free = [(4.0, 4.0, 2.5)] + [(o.centroid[0], o.centroid[1], 1.0) for o in others]
    extra = random_room(distractors, np.random.default_rng(seed + 100), extent=8.0,
                        avoid=keep_free, prefix="distractor")
    moved_extra = tuple(SceneObject(o.id, o.label, motion.apply(o.points)) for o in extra)
    return target, Scene(ref.objects + moved_extra, None, "reference"), motion



OFFICE_PLACES = (((2.0, 2.0), 0.0, False), ((2.0, 7.0), np.pi, False),
                 ((9.0, 2.0), 0.0, True), ((9.0, 7.0), np.pi / 2, True))


def office_pair(seed: int = 0) -> tuple[Scene, Scene, list[RigidMotion]]:
    """Target: one desk group (desk, chair, lamp) with far-away furniture. Reference: an office
    with four copies of the group, two of them mirrored, and a sofa between them.

    Returns the scenes and, per copy ``k`` (objects ``Desk k``, ``Chair k``, ``Lamp k``), the
    motion from the target group onto it.
    """
    rng = np.random.default_rng(seed)
    origin = np.array([2.0, 2.0, 0.0])
    group = desk_group((2.0, 2.0), 0.0, rng)
    far = [box_object("Sofa", "sofa", (7.0, 5.0), (2.0, 0.9, 0.8), 0.0, rng),
           box_object("Shelf", "shelf", (7.5, 1.0), (1.0, 0.4, 1.8), 0.0, rng)]
    motions, objects = [], []
    for k, (xy, yaw, mirror) in enumerate(OFFICE_PLACES):
        local = RigidMotion(yaw, np.array([xy[0], xy[1], 0.0]), mirror)
        motion = RigidMotion(yaw, local.translation - local.matrix @ origin, mirror)
        motions.append(motion)
        objects += [SceneObject(f"{o.id} {k}", o.label, motion.apply(o.points)) for o in group]
    objects.append(box_object("Office Sofa", "sofa", (5.5, 4.5), (2.0, 0.9, 0.8), 0.3, rng))
    return Scene(tuple(group + far), None, "study"), Scene(tuple(objects), None, "office"), motions


def map_problem(estimator: Estimator, target: Scene, reference: Scene, roi_ids: list[str]) -> MapProblem:
    """The map estimation's problem for the RoI objects ``roi_ids``, features computed as the
    estimator computes them."""
    kt, _ = estimator.keypoint_scene(target)
    kr, _ = estimator.keypoint_scene(reference)
    roi = [kt.index_of(i) for i in roi_ids]
    index, owner = kt.roi_rows(roi)
    field = InterpolatedField.over(kr, estimator.keypoint_features(kr), estimator.preset.idw_neighbours,
                                   estimator.preset.idw_softening)
    features = estimator.keypoint_features(kt)
    return MapProblem(kt, kr, roi, kt.points[index], owner, features.take(index), field, features)
