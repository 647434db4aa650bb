"""Packaging: Blender's own tool builds and validates the extension, which ships runtime code only,
carries the wheels every supported Blender needs, installs, enables, and stays tidy."""
from __future__ import annotations

import ast
import re
import sys
import tomllib
import zipfile
from pathlib import Path, PurePosixPath

import pytest

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
# Blender platform of an archive -> does a wheel's platform tag fit it
PLATFORM_WHEEL = {"linux_x64": lambda tag: tag.startswith("manylinux") and tag.endswith("_x86_64"),
                  "macos_arm64": lambda tag: tag.startswith("macosx_") and tag.endswith("_arm64"),
                  "macos_x64": lambda tag: tag.startswith("macosx_") and tag.endswith("_x86_64"),
                  "windows_x64": lambda tag: tag == "win_amd64"}

# Every Python file the zip may hold: the add-on package and core's runtime subpackages. A new
# runtime module is added here on purpose; data generation, training, evaluation and benchmark
# code (core/data, core/train, core/evaluate, core/bench) must never appear.
RUNTIME_PY = {
    "__init__.py",
    *(f"scene_analogy_addon/{m}.py" for m in (
        "__init__", "analogy", "batch", "compat", "export", "job", "keyframes", "lifecycle", "maplist",
        "panels", "preferences", "preview", "preview_plan", "properties", "results", "rooms",
        "statusbar", "units", "writeback")),
    *(f"scene_analogy_addon/operators/{m}.py" for m in (
        "__init__", "common", "export_json", "find", "labels", "transfer")),
    *(f"core/{m}.py" for m in ("__init__", "__main__", "errors", "estimator", "folders", "jsonio", "options",
                               "preset", "threads")),
    *(f"core/batch/{m}.py" for m in ("__init__", "manifest", "pool", "scene_job")),
    *(f"core/cli/{m}.py" for m in ("__init__", "batch", "estimator_options", "main", "transfer")),
    *(f"core/field/{m}.py" for m in ("__init__", "descriptor", "feature_cache", "forward", "handcrafted",
                                        "keypoint_features", "kinds")),
    *(f"core/geometry/{m}.py" for m in ("__init__", "grid", "polygon", "rigid")),
    *(f"core/mapping/{m}.py" for m in ("__init__", "arrangement", "both_ways", "coarse_to_fine", "places",
                                        "registration", "scenemap", "selection", "walls")),
    *(f"core/scene/{m}.py" for m in ("__init__", "assets", "keypoints", "labels", "languages", "sampling", "scene")),
    *(f"core/transfer/{m}.py" for m in ("__init__", "placement", "trajectory")),
}
DEV_PACKAGES = ("core/data/", "core/train/", "core/evaluate/", "core/bench/")
# Everything else the zip holds. ATTRIBUTION.md ships with the weights: they were trained on
# rooms furnished with CC-BY models, whose licence asks for credit wherever the work (or an
# adaptation) is distributed. The model card is documentation and stays out.
RUNTIME_DATA = {"blender_manifest.toml", "LICENSE", "presets/ATTRIBUTION.md"}
# A lazy import of a module that does not ship: the torch backend of the field, which only
# development code asks for (backend="torch"/"auto"; the Blender layer and the CLI use numpy).
UNSHIPPED_IMPORTS = {("core/field/descriptor.py", "core.train.field_torch")}


def manifest() -> dict:
    return tomllib.loads((ROOT / "blender_manifest.toml").read_text())


def blender_versions() -> list[list[str]]:
    """The rows of tools/blender_versions.txt: [bpy version, Python, optional 'ci']."""
    return [line.split() for line in (ROOT / "tools" / "blender_versions.txt").read_text().splitlines()
            if line.strip() and not line.startswith("#")]


def supported_pythons() -> set[str]:
    """The Pythons of the supported Blender versions: {'3.11', '3.13'}."""
    return {row[1] for row in blender_versions()}


def pins(path: Path) -> dict[str, str]:
    """The ``name==version`` lines of a requirements file (markers dropped; later lines win)."""
    found = {}
    for line in path.read_text().splitlines():
        if m := re.match(r"^\s*([A-Za-z0-9_.-]+)\s*==\s*([^\s;#]+)", line):
            found[m.group(1).lower()] = m.group(2)
    return found


def scipy_pin(python: str) -> str:
    """requirements.txt's scipy pin for that Python ('3.11' or '3.13'), its markers evaluated."""
    from packaging.requirements import Requirement

    for line in (ROOT / "requirements.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line.startswith("scipy"):
            req = Requirement(line)
            if req.marker is None or req.marker.evaluate({"python_version": python}):
                return next(s.version for s in req.specifier if s.operator == "==")
    raise AssertionError(f"no scipy pin for Python {python}")


# The pure-Python wheels the extension bundles (every platform, every Python)
PURE_WHEELS = {"threadpoolctl"}


def wheel_fields(name: str) -> tuple[str, str, str, tuple[str, ...]]:
    """(distribution, version, Python as '3.13' or 'any', platform tags) of a wheel file name."""
    dist, version, py, abi, platform = Path(name).name.removesuffix(".whl").split("-")
    python = "any" if (py, abi, platform) == ("py3", "none", "any") else f"{py[2]}.{py[3:]}"
    return dist, version, python, tuple(platform.split("."))


def fits(platform: str, wheel: str) -> bool:
    return any(tag == "any" or PLATFORM_WHEEL[platform](tag) for tag in wheel_fields(wheel)[3])


def test_the_main_job_needs_no_torch_or_pytest_and_holds_the_oldest_blender():
    runtime, dev = pins(ROOT / "requirements.txt"), pins(ROOT / "requirements-dev.txt")
    assert {"numpy", "scipy", "bpy", "matplotlib"} <= set(runtime) and not {"torch", "pytest"} & set(runtime)
    assert set(dev) == {"torch", "pytest"} and dev["torch"] == "2.13.0"
    assert "-r requirements.txt" in (ROOT / "requirements-dev.txt").read_text().splitlines()
    rows = blender_versions()
    order = sorted(rows, key=lambda r: tuple(map(int, r[0].split("."))))
    assert rows == order and runtime["bpy"] == rows[0][0]             # .venv holds the oldest
    assert [r[0] for r in rows if r[2:] == ["ci"]] == [rows[0][0], rows[-1][0]]   # CI: oldest and newest


def test_manifest_declares_what_blender_requires():
    m = manifest()
    assert m["id"] == "scene_analogy" and m["type"] == "add-on"
    assert m["license"] == ["SPDX:GPL-3.0-or-later"]
    assert m["blender_version_min"] == "4.2.0"
    assert m["permissions"]["files"]
    assert len(m["tagline"]) <= 64


def test_license_file_is_the_gpl_3_text():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.lstrip().startswith("GNU GENERAL PUBLIC LICENSE") and "Version 3, 29 June 2007" in text
    assert "END OF TERMS AND CONDITIONS" in text


def test_one_scipy_wheel_per_platform_and_supported_python_at_its_pinned_version():
    every = [Path(w).name for w in manifest()["wheels"]]
    names = [n for n in every if wheel_fields(n)[0] == "scipy"]
    assert {wheel_fields(n)[0] for n in every} == {"scipy", *PURE_WHEELS}   # Blender ships numpy; torch never
    assert all(wheel_fields(n)[1] == scipy_pin(wheel_fields(n)[2]) for n in names)
    assert sorted(manifest()["platforms"]) == ["linux-x64", "macos-arm64", "macos-x64", "windows-x64"]
    assert supported_pythons() == {"3.11", "3.13"}         # Blender 4.2-5.0: Python 3.11; 5.1+: Python 3.13
    for platform in PLATFORM_WHEEL:
        for python in supported_pythons():
            assert sum(fits(platform, n) and wheel_fields(n)[2] == python for n in names) == 1, (platform, python)
    assert len(names) == len(PLATFORM_WHEEL) * len(supported_pythons())


def test_the_pure_wheels_are_pure_and_at_their_pinned_version():
    runtime = pins(ROOT / "requirements.txt")
    pure = [Path(w).name for w in manifest()["wheels"] if wheel_fields(w)[0] in PURE_WHEELS]
    assert sorted(wheel_fields(n)[0] for n in pure) == sorted(PURE_WHEELS)
    for name in pure:
        dist, version, python, _ = wheel_fields(name)
        assert python == "any" and version == runtime[dist], name


def test_one_validated_archive_per_platform_with_its_wheels_for_both_pythons(archives):
    assert sorted(a.name for a in archives) == sorted(f"scene_analogy-{manifest()['version']}-{p}.zip"
                                                      for p in PLATFORM_WHEEL)
    for archive in archives:
        platform = archive.stem.rsplit("-", 1)[1]
        wheels = [n for n in zipfile.ZipFile(archive).namelist() if n.endswith(".whl")]
        assert all(fits(platform, w) for w in wheels)
        assert sorted(wheel_fields(w)[2] for w in wheels) == sorted([*supported_pythons(), *["any"] * len(PURE_WHEELS)])


def test_the_build_replaces_only_its_own_archives(archives):
    out = archives[0].parent
    assert (out / "notes.zip").read_text() == "not an archive of this build"
    assert (out / "scene_analogy-0.0.1-linux_x64.zip").read_text() == "an older build"


def test_archives_ship_runtime_code_only(archives):
    for archive in archives:
        names = [n for n in zipfile.ZipFile(archive).namelist() if not n.endswith("/")]
        python = {n for n in names if n.endswith(".py")}
        assert not [n for n in python if n.startswith(DEV_PACKAGES)]
        assert sorted(python - RUNTIME_PY) == [], "new runtime module? add it to RUNTIME_PY on purpose"
        assert sorted(RUNTIME_PY - python) == []
        data = {n for n in names if not n.endswith((".py", ".whl"))}
        presets = {n for n in data if re.fullmatch(r"presets/[\w.-]+\.(json|npz)", n)}
        assert {"presets/default.json", "presets/trained.json", "presets/field_trained.npz"} <= presets
        assert sorted(data - presets - RUNTIME_DATA) == []          # no model card, README, docs, tests
        assert all(n.startswith(("wheels/scipy-", *(f"wheels/{d}-" for d in PURE_WHEELS)))
                   for n in names if n.endswith(".whl"))


def _relative_imports(source: str, module: PurePosixPath) -> list[str]:
    """What the relative imports of ``module`` need, as paths from the package root without ``.py``.

    ``from .x import y`` needs the module (or package) x. ``from . import y`` needs y when y is a
    module of the source tree, else y is a name of the package, which is needed.
    """
    package = list(module.parent.parts)
    needed = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - (node.level - 1)]
            target = "/".join([*base, *(node.module.split(".") if node.module else [])])
            if node.module:
                needed.append(target)
                continue
            for alias in node.names:
                sub = f"{target}/{alias.name}".lstrip("/")
                is_module = (ROOT / f"{sub}.py").is_file() or (ROOT / sub / "__init__.py").is_file()
                needed.append(sub if is_module else target)
    return needed


def test_every_relative_import_of_the_zip_resolves_inside_it(archives):
    linux = next(a for a in archives if a.name.endswith("-linux_x64.zip"))
    z = zipfile.ZipFile(linux)
    shipped = set(z.namelist())
    unresolved = []
    for name in sorted(n for n in shipped if n.endswith(".py")):
        for path in _relative_imports(z.read(name).decode("utf-8"), PurePosixPath(name)):
            resolves = {f"{path}.py", f"{path}/__init__.py" if path else "__init__.py"} & shipped
            if not resolves and (name, path.replace("/", ".")) not in UNSHIPPED_IMPORTS:
                unresolved.append(f"{name}: {path}")
    assert unresolved == []
    assert len({(n, p) for n in shipped if n.endswith(".py")
                for p in _relative_imports(z.read(n).decode("utf-8"), PurePosixPath(n))}) > 50


def test_extension_is_installed_and_enabled(installed):
    import bpy

    assert installed.package.__name__ == installed.name
    assert installed.folder.parent.name == "scene_analogy_tests"
    assert installed.name in bpy.context.preferences.addons.keys()
    assert hasattr(bpy.types.Scene, "scene_analogy")
    for op in ("find", "cancel", "transfer_objects", "transfer_path", "export_json", "set_label"):
        assert hasattr(bpy.ops.scene_analogy, op)


def test_blender_installed_the_scipy_wheel_for_its_own_python_only(installed):
    import bpy

    pin = scipy_pin(f"{sys.version_info[0]}.{sys.version_info[1]}")
    python = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    local = Path(bpy.utils.user_resource("EXTENSIONS")) / ".local" / "lib"
    assert [p.name for p in local.iterdir()] == [python]
    [wheel_info] = (local / python / "site-packages").glob("scipy-*.dist-info")
    assert wheel_info.name == f"scipy-{pin}.dist-info"
    tag = f"cp{sys.version_info[0]}{sys.version_info[1]}"
    assert f"Tag: {tag}-{tag}-" in (wheel_info / "WHEEL").read_text()
    for dist in PURE_WHEELS:
        [info] = (local / python / "site-packages").glob(f"{dist}-*.dist-info")
        assert info.name == f"{dist}-{pins(ROOT / 'requirements.txt')[dist]}.dist-info"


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
