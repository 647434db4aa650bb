"""Packaging: Blender's own tool builds and validates the extension, which installs, enables, and stays tidy."""
from __future__ import annotations

import ast
import re
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
PLATFORM_WHEEL = {"linux_x64": "manylinux_2_17_x86_64", "macos_arm64": "macosx_12_0_arm64",
                  "macos_x64": "macosx_10_13_x86_64", "windows_x64": "win_amd64"}


def manifest() -> dict:
    return tomllib.loads((ROOT / "blender_manifest.toml").read_text())


def test_manifest_declares_what_blender_requires():
    m = manifest()
    assert m["id"] == "scene_analogy" and m["type"] == "add-on"
    assert m["license"] == ["SPDX:GPL-3.0-or-later"]
    assert m["blender_version_min"] == "4.2.0"
    assert m["permissions"]["files"]
    assert len(m["tagline"]) <= 64


def test_only_scipy_wheels_at_the_pinned_version_are_bundled():
    pin = re.search(r"^scipy==(\S+)", (ROOT / "requirements.txt").read_text(), re.M).group(1)
    names = [Path(w).name for w in manifest()["wheels"]]
    assert {n.split("-")[0] for n in names} == {"scipy"}
    assert {n.split("-")[1] for n in names} == {pin}
    assert all("-cp311-cp311-" in n for n in names)   # Blender 4.2-5.0 all embed Python 3.11
    assert sorted(manifest()["platforms"]) == ["linux-x64", "macos-arm64", "macos-x64", "windows-x64"]


def test_one_validated_archive_per_platform_with_only_its_wheel(archives):
    assert sorted(a.name for a in archives) == sorted(f"scene_analogy-{manifest()['version']}-{p}.zip"
                                                      for p in PLATFORM_WHEEL)
    for archive in archives:
        platform = archive.stem.rsplit("-", 1)[1]
        names = zipfile.ZipFile(archive).namelist()
        wheels = [n for n in names if n.endswith(".whl")]
        assert len(wheels) == 1 and PLATFORM_WHEEL[platform] in wheels[0]
        assert {"__init__.py", "blender_manifest.toml", "scene_analogy_addon/__init__.py",
                "core/estimator.py", "presets/default.json"} <= set(names)
        dev = [n for n in names if n.split("/")[0] in {"tests", "tools", "examples", "dist", "out", "cache"}
               or "__pycache__" in n or n.startswith(".") or n.endswith((".pyc", ".gitignore"))]
        assert dev == []


def test_extension_is_installed_and_enabled(installed):
    import bpy

    assert installed.package.__name__ == installed.name
    assert installed.folder.parent.name == "scene_analogy_tests"
    assert installed.name in bpy.context.preferences.addons.keys()
    assert hasattr(bpy.types.Scene, "scene_analogy")
    for op in ("find", "cancel", "transfer_objects", "transfer_path", "export_json", "set_label"):
        assert hasattr(bpy.ops.scene_analogy, op)


def _sys_path_uses(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [f"{path}:{node.lineno}" for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and node.attr == "path"
            and isinstance(node.value, ast.Name) and node.value.id == "sys"]


def test_no_source_of_the_extension_mentions_sys_path(installed):
    sources = [p for p in installed.folder.rglob("*.py") if "wheels" not in p.parts]
    assert len(sources) > 10
    assert [use for p in sources for use in _sys_path_uses(p)] == []


def test_enabling_and_running_the_extension_leaves_sys_path_and_its_folder_alone(installed, rooms):
    import addon_utils
    import bpy

    files_before = sorted(p for p in installed.folder.rglob("*") if "__pycache__" not in p.parts)
    path_before = list(sys.path)
    addon_utils.disable(installed.name)
    addon_utils.enable(installed.name, default_set=True)
    bpy.context.scene.scene_analogy.reference_collection = bpy.data.collections["RoomB"]
    bpy.context.scene.scene_analogy.target_collection = bpy.data.collections["RoomA"]
    assert bpy.ops.scene_analogy.find() == {"FINISHED"}
    assert bpy.ops.scene_analogy.transfer_objects(objects="Book") == {"FINISHED"}
    assert sys.path == path_before
    assert sorted(p for p in installed.folder.rglob("*") if "__pycache__" not in p.parts) == files_before
