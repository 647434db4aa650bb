"""Calibrate a bundled preset's validity threshold rho_valid on validation pairs and write it back.

    python tools/calibrate_preset.py default [--cache cache] [--seed 1]

The pairs are those ``python -m core.evaluate`` calibrates its other fields on
(``core.evaluate.run.calibration_pairs``: validation rooms, never the held-out
test rooms); the threshold is the one that maximises Chamfer accuracy@0.15 there
(``core.evaluate.methods.calibrate_validity``). Every other setting of
``presets/NAME.json`` is kept. Prints the old and the new threshold.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from core.data.shapes import ShapeLibrary  # noqa: E402
from core.evaluate.methods import calibrate_validity  # noqa: E402
from core.evaluate.run import calibration_pairs  # noqa: E402
from core.field.kinds import preset_field  # noqa: E402
from core.folders import PRESETS as PRESET_DIR  # noqa: E402
from core.preset import available_presets, load_preset  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("preset", help="a bundled preset's name (presets/NAME.json)")
    parser.add_argument("--cache", default="cache")
    parser.add_argument("--seed", type=int, default=1, help="seed of the validation pairs")
    args = parser.parse_args()
    if args.preset not in available_presets():
        parser.exit(2, f"error: no bundled preset named '{args.preset}' (available: "
                       f"{', '.join(available_presets())})\n")
    preset = load_preset(args.preset)
    path = PRESET_DIR / f"{args.preset}.json"
    pairs = calibration_pairs(ShapeLibrary.load(Path(args.cache)), Path(args.cache), args.seed)
    rho = calibrate_validity(preset, preset_field(preset), pairs)
    data = json.loads(path.read_text())
    data["rho_valid"] = round(float(rho), 4)
    path.write_text(json.dumps(data, indent=1) + "\n")
    load_preset(args.preset)
    print(json.dumps({"preset": args.preset, "rho_valid_before": preset.rho_valid,
                      "rho_valid": data["rho_valid"], "calibration_pairs": len(pairs)}, indent=1))


if __name__ == "__main__":
    main()
