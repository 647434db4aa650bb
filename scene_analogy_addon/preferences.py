"""Add-on preferences: how densely objects are sampled and which estimator preset runs; the cache folder."""
import bpy
from bpy.props import EnumProperty, IntProperty

from ..core import DEFAULT_PRESET, SURFACE_SAMPLES, available_presets
from .analogy import Options

ADDON_PACKAGE = __package__.rpartition(".")[0]   # the extension's own package (bl_ext.<repo>.<id>)


PRESET_ITEMS = [(name, name, f"Estimator preset '{name}' (presets/{name}.json)") for name in available_presets()]


class SCENE_ANALOGY_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_PACKAGE

    surface_samples: IntProperty(
        name="Surface Samples", default=SURFACE_SAMPLES.default, min=SURFACE_SAMPLES.minimum,
        max=SURFACE_SAMPLES.maximum,
        description="Points sampled on each object's surface; the estimator keeps a farthest-point subset")
    preset: EnumProperty(name="Preset", items=PRESET_ITEMS, default=DEFAULT_PRESET,
                         description="Estimator settings and descriptor field from the presets folder "
                                     "('default': hand-crafted field; 'trained': the trained network)")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "surface_samples")
        layout.prop(self, "preset")


def user_cache_folder() -> str | None:
    """The extension's user folder for the feature cache; None when not installed as an extension."""
    try:
        return bpy.utils.extension_path_user(ADDON_PACKAGE, path="cache", create=True)
    except ValueError:         # loaded from the source tree, not as an extension
        return None


def options(context: bpy.types.Context) -> Options:
    """The run options from the preferences (defaults when the add-on is not enabled as such)."""
    addon = context.preferences.addons.get(ADDON_PACKAGE)
    if addon is None:
        return Options()
    prefs = addon.preferences
    return Options(surface_samples=prefs.surface_samples, preset=prefs.preset,
                   cache_dir=user_cache_folder())


CLASSES = (SCENE_ANALOGY_AP_preferences,)
