"""Bundle trained weights into presets/: the weight file, the preset ``trained``, the attribution list.

    python tools/bundle_model.py [--weights cache/train/field.npz] [--cache cache]

Copies the exported field (plain .npz, checked by ``core.field.load_field``) to
``presets/field_trained.npz``, calibrates the validity threshold rho_valid on
validation pairs (never the held-out test rooms), points
``presets/trained.json`` at both (the default preset's field is the hand-crafted
one, ``presets/MODEL_CARD.md``), and writes ``presets/ATTRIBUTION.md`` listing every CC-BY model of the shape
library the training data was built from (creator, catalog, licence). Prints
the training record for the model card.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from core.data.shapes import ShapeLibrary  # noqa: E402
from core.evaluate.methods import calibrate_validity  # noqa: E402
from core.evaluate.run import calibration_pairs  # noqa: E402
from core.field.descriptor import DescriptorField, load_field  # noqa: E402
from core.folders import PRESETS as PRESET_DIR  # noqa: E402
from core.preset import load_preset  # noqa: E402


def attribution_markdown(rows: list[dict[str, str]]) -> str:
    lines = ["# Attribution of the furniture models used to build the training data", "",
             "The bundled descriptor field was trained on rooms furnished with these Sweet Home 3D",
             "models (Debian package `sweethome3d-furniture`), which are licensed CC-BY: each is",
             "credited here. The models themselves are not shipped.", "",
             "| model | creator | catalog | license |", "|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["catalog"], r["name"])):
        lines.append(f"| {r['name']} | {r['creator']} | {r['catalog']} | {r['license']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default="cache/train/field.npz")
    parser.add_argument("--cache", default="cache")
    parser.add_argument("--seed", type=int, default=1, help="seed of the validation pairs")
    args = parser.parse_args()
    weights = load_field(args.weights)
    if not weights.meta.get("trained"):
        raise SystemExit(f"{args.weights}: not a trained field")
    library = ShapeLibrary.load(Path(args.cache))
    pairs = calibration_pairs(library, Path(args.cache), args.seed)
    rho = calibrate_validity(replace(load_preset("untrained"), trained=True), DescriptorField(weights), pairs)
    target = PRESET_DIR / "field_trained.npz"
    if Path(args.weights).resolve() != target.resolve():     # re-calibrating the bundled field
        shutil.copyfile(args.weights, target)
    base = json.loads((PRESET_DIR / "untrained.json").read_text())
    base.update({"name": "trained", "field_kind": "network", "field_file": target.name, "trained": True,
                 "rho_valid": round(float(rho), 4),
                 "description": "The descriptor network trained by core.train on procedural + AI2-THOR "
                                "rooms (see MODEL_CARD.md)."})
    (PRESET_DIR / "trained.json").write_text(json.dumps(base, indent=1) + "\n")
    rows = library.attributions()
    (PRESET_DIR / "ATTRIBUTION.md").write_text(attribution_markdown(rows))
    load_preset("trained")
    print(json.dumps({"weights": str(target), "bytes": target.stat().st_size, "rho_valid": rho,
                      "calibration_pairs": len(pairs),
                      "attributions": len(rows), "meta": weights.meta}, indent=1))


if __name__ == "__main__":
    main()
