"""The descriptor field a preset names (``Preset.field_kind``, paper §3.2).

* ``network``: the context descriptor network of Eq. 1 with the preset's weight
  file (``descriptor.py``), in numpy or, as an optional fast path, torch.
* ``handcrafted``: the label-wise distance histograms of ``handcrafted.py``; it
  has no weights and runs in numpy alone, so the backend does not apply.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from .descriptor import DescriptorField, load_field
from .handcrafted import HandcraftedField

if TYPE_CHECKING:
    from ..preset import Preset


def preset_field(preset: Preset, backend: str = "numpy") -> DescriptorField | HandcraftedField:
    """The field of ``preset``; ``backend`` is the network's ("numpy", "torch", "auto")."""
    if preset.field_kind == "handcrafted":
        return HandcraftedField()
    return DescriptorField(load_field(preset.field_path), backend=backend)
