"""The Blender layer of Scene Analogy: everything that imports ``bpy``.

``export`` (objects -> keypoint scenes), ``job`` (the estimator on a worker
thread), ``analogy`` (the actions), ``writeback`` and ``keyframes`` (results
into the reference room), ``operators``, ``panels``, ``properties``,
``preferences``, ``preview``; ``batch`` is the headless command line. The
estimator itself is ``..core`` and never imports bpy.
"""
from __future__ import annotations

import bpy

from . import operators, panels, preferences, preview, properties

_CLASSES = (*properties.CLASSES, *preferences.CLASSES, *operators.CLASSES, *panels.CLASSES)
_DRAW_HANDLERS: list = []


def register() -> None:
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    properties.register_properties()
    if not bpy.app.background:
        _DRAW_HANDLERS.append(preview.add_handler())


def unregister() -> None:
    while _DRAW_HANDLERS:
        preview.remove_handler(_DRAW_HANDLERS.pop())
    properties.unregister_properties()
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
