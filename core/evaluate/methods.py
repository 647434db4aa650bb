"""The table's rows: our estimator, its ablations and the baselines (paper §4, §4.1.2).

* Ours: the estimator with a preset (default: the bundled one, whose field is
  the hand-crafted one; ``presets/MODEL_CARD.md`` says why).
* Other fields through the same map estimation: the hand-crafted field (the
  paper's "3D point feature field" baseline, ``field/handcrafted.py``), the
  trained network (preset ``trained``) and a seeded untrained network
  (preset ``untrained``), each row the preset of Ours with that field; the
  row of Ours' own field is left out. Each field's costs live on a scale of
  its own, so its validity threshold rho_valid is calibrated on pairs from
  the validation rooms (``calibrate_validity``): the threshold that
  maximises Chamfer accuracy@0.15 there, as the bundled presets' were.
* w/o local displacement (§4.1.2, Table 4): the same preset with no local
  stage (no per-object motions, registration or free displacements), so the
  map is the refined affine map alone.
* w/o semantic embedding (supplement B.2): the field sees distances only:
  a network's s_phi(label) is zeroed at inference, the hand-crafted field
  counts every neighbour as one class.
* Ours, every place: the estimator as the Blender panel and the batch run it
  (``places``, K = the front-ends' default), its best place scored. The other
  rows ask for the paper's plain top-K; the two searches keep different
  candidates (every place: K times the coarse candidates, up to two refined
  per place; plain: the six best refined, often of one place), so their best
  maps differ on some pairs.
* Rigid label matcher and scene graph matching (``baselines.py``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from ..errors import BadInput
from ..estimator import Estimate, Estimator, Field
from ..field.descriptor import DescriptorField, FieldWeights
from ..field.handcrafted import HandcraftedField
from ..field.kinds import preset_field
from ..options import TOP_K
from ..preset import Preset, load_preset
from ..scene.scene import Scene
from .baselines import RigidLabelMatcher, SceneGraphMatcher
from .harness import NamedMethod, PairScore, score_pair
from .pairs import ScenePair

METHOD_KEYS = ("graph", "rigid", "handcrafted", "trained", "untrained", "no-semantic", "no-local",
               "places", "ours")
# Rows of another field through our map estimation: key -> (row name, the field's preset or None
# for the hand-crafted field, which needs no weights).
FIELD_ROWS: dict[str, tuple[str, str | None]] = {
    "handcrafted": ("3D point feature field (hand-crafted)", None),
    "trained": ("Ours, trained network field", "trained"),
    "untrained": ("Ours, untrained network field", "untrained"),
}


@dataclass(frozen=True)
class EveryPlace:
    """An estimator asked for every analogous place, as the Blender panel and the batch ask
    (K = the front-ends' default); the harness scores the best one."""

    estimator: Estimator
    places: int = TOP_K.default

    def estimate(self, target: Scene, reference: Scene, roi_ids: Sequence[str], top_k: int = 1,
                 seed: int = 0) -> Estimate:
        return self.estimator.estimate(target, reference, roi_ids, top_k=max(top_k, self.places),
                                       seed=seed, places=True)


def parse_method_keys(text: str) -> list[str]:
    """The comma-separated ``--methods`` list, checked against ``METHOD_KEYS``."""
    keys = [k.strip() for k in text.split(",") if k.strip()]
    unknown = [k for k in keys if k not in METHOD_KEYS]
    if unknown:
        raise BadInput(f"--methods: unknown method '{unknown[0]}' "
                       f"(choose from {', '.join(METHOD_KEYS)})")
    if not keys:
        raise BadInput("--methods: no method given")
    return keys


def without_semantics(field: DescriptorField | HandcraftedField) -> DescriptorField | HandcraftedField:
    """The same field blind to labels: a network's semantic embedding table zeroed
    (distance-only tokens), the hand-crafted field's neighbours counted as one class."""
    if isinstance(field, HandcraftedField):
        return replace(field, semantic=False)
    weights = field.weights
    arrays = dict(weights.arrays)
    arrays["sem.table"] = np.zeros_like(arrays["sem.table"])
    return DescriptorField(FieldWeights(weights.config, arrays,
                                        {**weights.meta, "ablation": "no semantic embedding"}),
                           backend=field.backend)


def with_field_of(preset: Preset, source: str | None) -> Preset:
    """``preset`` with the field of the bundled preset ``source`` (None: the hand-crafted field)."""
    if source is None:
        return replace(preset, field_kind="handcrafted", field_file="", trained=False)
    other = load_preset(source)
    return replace(preset, field_kind=other.field_kind, field_file=other.field_file,
                   trained=other.trained, rho_valid=other.rho_valid)


def same_field(a: Preset, b: Preset) -> bool:
    return (a.field_kind, a.field_file if a.field_kind == "network" else "") == \
        (b.field_kind, b.field_file if b.field_kind == "network" else "")


def field_description(preset: Preset) -> str:
    if preset.field_kind == "handcrafted":
        return "hand-crafted field"
    return f"{'trained' if preset.trained else 'UNTRAINED'} network field '{preset.field_file}'"


def validity_accuracy(scores: Sequence[PairScore], rho: float) -> float:
    """Chamfer accuracy@0.15 the scored pairs would have if maps costing >= rho were dropped."""
    hits = []
    for s in scores:
        kept = s.cost is not None and s.cost < rho
        hits.append(s.chamfer_accuracy[0.15] if (s.mappable and kept) else
                    float(not s.mappable and not kept))
    return float(np.mean(hits))


def calibrate_validity(preset: Preset, field: Field, pairs: Sequence[ScenePair]) -> float:
    """The rho_valid that maximises Chamfer accuracy@0.15 on ``pairs`` (validation rooms).

    Every pair is estimated once without a threshold; a candidate threshold is
    the midpoint between consecutive best-map costs (the lowest one of ties).
    """
    open_ended = NamedMethod("calibration", Estimator(replace(preset, rho_valid=np.inf), field=field))
    scores = [score_pair(open_ended, p, bijectivity=False) for p in pairs]
    costs = sorted({s.cost for s in scores if s.cost is not None})
    if not costs:
        return preset.rho_valid
    candidates = [costs[0] / 2] + [(a + b) / 2 for a, b in zip(costs, costs[1:])] + [costs[-1] * 1.5]
    return max(candidates, key=lambda rho: (validity_accuracy(scores, rho), -rho))


def calibrated(preset: Preset, field: Field, calibration: Sequence[ScenePair]
               ) -> tuple[Preset, str]:
    """The preset with rho_valid calibrated on ``calibration`` (if any), and how it was set."""
    if not calibration:
        return preset, f"rho_valid {preset.rho_valid:.3f}: preset's"
    rho = calibrate_validity(preset, field, calibration)
    return (replace(preset, rho_valid=rho),
            f"rho_valid {rho:.3f}: calibrated on {len(calibration)} validation pairs")


def build_methods(preset: Preset, keys: Sequence[str] = METHOD_KEYS,
                  calibration: Sequence[ScenePair] = ()) -> list[NamedMethod]:
    """The requested rows, in table order (baselines first, ours last).

    With ``calibration`` pairs the rho_valid of the other fields' rows is
    calibrated on them, as the bundled presets' were; without, they keep their
    presets'. A field row whose field is Ours' own is left out.
    """
    rows: list[NamedMethod] = []
    own_row = ""
    for key in (k for k in METHOD_KEYS if k in keys):
        if key == "graph":
            rows.append(NamedMethod("Scene graph matching", SceneGraphMatcher()))
        elif key == "rigid":
            rows.append(NamedMethod("Rigid label matcher", RigidLabelMatcher()))
        elif key in FIELD_ROWS:
            name, source = FIELD_ROWS[key]
            other = with_field_of(preset, source)
            if same_field(other, preset):
                own_row = f"; it is the row '{name}', so that row is not repeated"
                continue
            field = preset_field(other)
            tuned, how = calibrated(other, field, calibration)
            rows.append(NamedMethod(name, Estimator(tuned, field=field),
                                    f"{field_description(other)}, our map estimation "
                                    f"(preset '{preset.name}', {how})"))
        elif key == "no-semantic":
            rows.append(NamedMethod("Ours w/o semantic embedding",
                                    Estimator(preset, field=without_semantics(preset_field(preset))),
                                    "the field blind to labels: a network's s_phi(label) zeroed, "
                                    "the hand-crafted field's classes merged"))
        elif key == "no-local":
            affine = replace(preset, local_steps=0, object_steps=0, register_objects=False)
            rows.append(NamedMethod("Ours w/o local displacement", Estimator(affine),
                                    "the refined affine map alone: no per-object motions, "
                                    "registration or free displacements"))
        elif key == "places":
            rows.append(NamedMethod("Ours, every place (Blender panel and batch)",
                                    EveryPlace(Estimator(preset)),
                                    f"preset '{preset.name}', every analogous place "
                                    f"(K = {TOP_K.default}), as the Blender panel and batch "
                                    "search; its best place scored"))
        elif key == "ours":
            rows.append(NamedMethod("Ours", Estimator(preset),
                                    f"preset '{preset.name}' ({field_description(preset)}){own_row}"))
    return rows
