"""Download the Python wheels the extension bundles (those listed in blender_manifest.toml).

Blender ships numpy, so the extension bundles scipy, one wheel per platform and
per Python (Blender 4.2-5.0 embed CPython 3.11, Blender 5.1+ CPython 3.13), and
pure-Python wheels (``py3-none-any``: threadpoolctl) that serve every platform
and Python. The manifest's ``wheels`` list is the single source of truth: this
tool reads each file name, checks that its version is requirements.txt's pin for
that wheel's Python (a pure wheel: for every Python of the manifest), and fetches
exactly that file with ``pip download --only-binary=:all: --no-deps`` (a CPython
wheel with ``--platform <tag> --python-version <from the wheel's tag, e.g. cp313:
3.13>``) into the git-ignored ``wheels/`` folder (which it marks ignored by itself).

    python tools/fetch_wheels.py                      # every platform of the manifest
    python tools/fetch_wheels.py --platform linux-x64 # only what that Blender platform needs
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = ROOT / "blender_manifest.toml"
REQUIREMENTS = ROOT / "requirements.txt"

# Blender platform name -> predicate on a wheel platform tag.
BLENDER_PLATFORMS = {
    "linux-x64": lambda tag: tag.startswith("manylinux") and tag.endswith("x86_64"),
    "macos-arm64": lambda tag: tag.startswith("macosx") and tag.endswith("arm64"),
    "macos-x64": lambda tag: tag.startswith("macosx") and tag.endswith("x86_64"),
    "windows-x64": lambda tag: tag == "win_amd64",
}


@dataclass(frozen=True)
class Wheel:
    """A wheel named in the manifest, split into the fields of its file name (PEP 427)."""

    relpath: str
    distribution: str
    version: str
    python_tag: str
    abi_tag: str
    platform_tags: tuple[str, ...]

    @property
    def path(self) -> Path:
        return (ROOT / self.relpath).resolve()

    @property
    def pure(self) -> bool:
        """A pure-Python wheel (``py3-none-any``): one file for every platform and Python."""
        return (self.python_tag, self.abi_tag, self.platform_tags) == ("py3", "none", ("any",))

    @property
    def python_version(self) -> str:
        """The CPython version the wheel is built for: ``cp313`` -> ``3.13``."""
        if not re.fullmatch(r"cp3\d+", self.python_tag):
            raise SystemExit(f"{MANIFEST.name}: '{self.relpath}' is neither a CPython 3 wheel nor "
                             f"py3-none-any (tag {self.python_tag}-{self.abi_tag})")
        return f"3.{self.python_tag[3:]}"

    def fits(self, blender_platform: str) -> bool:
        return self.pure or any(BLENDER_PLATFORMS[blender_platform](t) for t in self.platform_tags)


def parse_wheel(relpath: str) -> Wheel:
    name = Path(relpath).name
    parts = name.removesuffix(".whl").split("-")
    if not name.endswith(".whl") or len(parts) != 5:
        raise SystemExit(f"{MANIFEST.name}: '{relpath}' is not a wheel file name")
    dist, version, py, abi, plat = parts
    return Wheel(relpath, dist, version, py, abi, tuple(plat.split(".")))


def manifest_wheels() -> list[Wheel]:
    with MANIFEST.open("rb") as fh:
        return [parse_wheel(w) for w in tomllib.load(fh).get("wheels", [])]


def pinned_version(distribution: str, python_version: str) -> str:
    """The ``==`` pin of ``distribution`` in requirements.txt for that Python (markers evaluated)."""
    from packaging.requirements import Requirement  # noqa: PLC0415 - pip's and matplotlib's dependency

    for line in REQUIREMENTS.read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or line.startswith("-"):
            continue
        req = Requirement(line)
        if req.name.lower() != distribution.lower():
            continue
        if req.marker is not None and not req.marker.evaluate({"python_version": python_version}):
            continue
        pins = [s.version for s in req.specifier if s.operator == "=="]
        if pins:
            return pins[0]
    raise SystemExit(f"{REQUIREMENTS.name}: no '{distribution}==...' pin for Python {python_version}, "
                     "whose wheel the extension bundles")


def check_pins(wheels: list[Wheel]) -> None:
    pythons = sorted({w.python_version for w in wheels if not w.pure})
    for w in wheels:
        if w.distribution.lower() in {"numpy", "torch"}:
            raise SystemExit(f"{MANIFEST.name}: '{w.relpath}': Blender ships numpy and torch is never bundled")
        for python in pythons if w.pure else [w.python_version]:
            pin = pinned_version(w.distribution, python)
            if w.version != pin:
                raise SystemExit(f"{MANIFEST.name}: '{w.relpath}' is version {w.version}, requirements.txt "
                                 f"pins {w.distribution}=={pin} for Python {python}")


def download(wheel: Wheel) -> None:
    """Fetch one wheel with pip; the downloaded file must be exactly the named one."""
    wheel.path.parent.mkdir(parents=True, exist_ok=True)
    target = [] if wheel.pure else [
        "--python-version", wheel.python_version, "--implementation", "cp", "--abi", wheel.abi_tag,
        *[a for tag in wheel.platform_tags for a in ("--platform", tag)]]
    cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check",
           "--only-binary=:all:", "--no-deps", *target,
           "--dest", str(wheel.path.parent), f"{wheel.distribution}=={wheel.version}"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise SystemExit(f"pip could not download {wheel.path.name}: {tail}")
    if not wheel.path.is_file():
        raise SystemExit(f"pip downloaded a different file than {wheel.path.name}; fix the manifest name")


def mark_ignored(folder: Path) -> None:
    """Make git ignore the wheel folder (and this marker) wherever the repository is cloned."""
    folder.mkdir(parents=True, exist_ok=True)
    marker = folder / ".gitignore"
    if not marker.exists():
        marker.write_text("# Downloaded by tools/fetch_wheels.py; never committed.\n*\n", encoding="utf-8")


def fetch(platforms: list[str] | None = None) -> list[Path]:
    """Download the manifest's wheels that are missing (for ``platforms``, default all); return their paths."""
    wheels = manifest_wheels()
    check_pins(wheels)
    wanted = [w for w in wheels if platforms is None or any(w.fits(p) for p in platforms)]
    for w in wanted:
        mark_ignored(w.path.parent)
        if not w.path.is_file():
            download(w)
    return [w.path for w in wanted]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--platform", action="append", choices=sorted(BLENDER_PLATFORMS),
                        help="only the wheels this Blender platform needs (repeatable)")
    args = parser.parse_args(argv)
    for path in fetch(args.platform):
        print(f"{path.relative_to(ROOT)}  {path.stat().st_size / 2**20:.1f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
