"""Scene Analogy — a Blender extension for 3D scene analogies (neural contextual scene maps, ICCV 2025).

The repository root is the add-on package: ``scene_analogy_addon`` holds the
Blender layer, ``core`` the bpy-free estimator, ``presets`` its weights. This
file only hands registration to the Blender layer, importing it on demand so
that importing the package itself (as test runners and ``python -m core`` do
with the repository root) never pulls in bpy.
"""


def register() -> None:
    from .scene_analogy_addon import register as register_addon

    register_addon()


def unregister() -> None:
    from .scene_analogy_addon import unregister as unregister_addon

    unregister_addon()
