"""Manifests: many estimate-and-transfer jobs in one file (docs/formats.md §9).

A manifest lists jobs, each a target room, a reference room, a region of
interest and the transfers to do with the map found (paper §4.2: object
placement and trajectory transfer). ``read_manifest`` validates all of it
before anything runs: every problem is one ``BadInput`` naming the manifest,
the job and the field. Relative paths are relative to the manifest's folder.

``Shard`` takes every N-th job (``--shard K/N``), so a farm manager or a job
array can spread one manifest over machines without a scheduler of ours;
``outputs_current`` is the done test that makes a run resumable: a job whose
outputs all exist and are no older than its inputs is skipped.
"""
from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from ..errors import BadInput
from ..jsonio import read_json
from ..options import AGENT_RADIUS, SEED, TOP_K, Bounded
from ..preset import load_preset
from ..transfer.trajectory import MODES

MANIFEST_FORMAT = "scene-analogy.manifest/1"
DEFAULTABLE = ("top_k", "seed", "preset", "places")    # job settings ``defaults`` may set


@dataclass(frozen=True)
class ObjectTransfer:
    """Place the props of ``objects`` (docs/formats.md §5) with map ``map_index``."""

    objects: Path
    out: Path
    map_index: int = 0


@dataclass(frozen=True)
class PathTransfer:
    """Transfer the agent path of ``path`` (docs/formats.md §6) with map ``map_index``."""

    path: Path
    out: Path
    map_index: int = 0
    mode: str = "planned"
    agent_radius: float = 0.25


Transfer = ObjectTransfer | PathTransfer


@dataclass(frozen=True)
class Job:
    """One estimate (docs/formats.md §2) and the transfers that use its maps."""

    id: str
    target: Path
    reference: Path
    roi: tuple[str, ...]
    out: Path
    top_k: int = 1
    seed: int = 0
    preset: str | None = None
    transfers: tuple[Transfer, ...] = ()
    places: bool = False          # every analogous place (``estimate --places``, the Blender batch's maps)

    @property
    def inputs(self) -> tuple[Path, ...]:
        return (self.target, self.reference) + tuple(
            t.objects if isinstance(t, ObjectTransfer) else t.path for t in self.transfers)

    @property
    def outputs(self) -> tuple[Path, ...]:
        return (self.out,) + tuple(t.out for t in self.transfers)


@dataclass(frozen=True)
class Manifest:
    path: Path
    jobs: tuple[Job, ...]


@dataclass(frozen=True)
class Shard:
    """Shard ``index`` (1-based) of ``count``: the jobs at positions index - 1 + k * count."""

    index: int = 1
    count: int = 1

    @classmethod
    def parse(cls, text: str) -> "Shard":
        """``K/N`` with 1 <= K <= N; anything else is a BadInput."""
        head, _, tail = text.partition("/")
        if not (head.strip().isdigit() and tail.strip().isdigit()):
            raise BadInput(f"--shard must be K/N (e.g. 1/4), got '{text}'")
        index, count = int(head), int(tail)
        if not 1 <= index <= count:
            raise BadInput(f"--shard {text}: K must be between 1 and N")
        return cls(index, count)

    def select(self, jobs: Sequence[Job]) -> list[Job]:
        return list(jobs[self.index - 1::self.count])

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"


def outputs_current(inputs: Sequence[Path], outputs: Sequence[Path]) -> bool:
    """Every output exists and none is older than any input (as ``make`` decides)."""
    try:
        written = min(p.stat().st_mtime for p in outputs)
    except (FileNotFoundError, ValueError):
        return False
    try:
        changed = max((p.stat().st_mtime for p in inputs), default=0.0)
    except FileNotFoundError:
        return False
    return written >= changed


# ----------------------------------------------------------------------------------------
# reading and validation
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Fields:
    """One JSON object of the manifest, with the place to name in error messages."""

    data: dict[str, Any]
    where: str
    folder: Path

    def get(self, name: str, kind: type | tuple[type, ...], default: Any = None,
            check: Callable[[Any], bool] = lambda v: True, expected: str = "") -> Any:
        """The field ``name`` of type ``kind`` passing ``check``; required unless a default
        is given; JSON booleans are not numbers here."""
        if name not in self.data:
            if default is None:
                raise BadInput(f"{self.where}: '{name}' is missing")
            return default
        value = self.data[name]
        wrong_type = not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool)
        if wrong_type or not check(value):
            raise BadInput(f"{self.where}: '{name}' must be {expected or kind.__name__}, got {value!r}")
        return value

    def bounded(self, name: str, option: Bounded, integer: bool, default: Any = None) -> Any:
        """The number ``name`` within ``option``'s range (the range every front-end checks);
        missing: ``default``, or the option's own default."""
        return self.get(name, int if integer else (int, float),
                        option.default if default is None else default,
                        lambda v: option.minimum <= v <= option.maximum,
                        f"{'an integer' if integer else 'a number'} from {option.minimum} to {option.maximum}")

    def file(self, name: str, must_exist: bool) -> Path:
        text = self.get(name, str, check=bool, expected="a file path")
        path = Path(text) if os.path.isabs(text) else self.folder / text
        if must_exist and not path.is_file():
            raise BadInput(f"{self.where}: '{name}' file '{text}' not found")
        if not must_exist and not path.parent.is_dir():
            raise BadInput(f"{self.where}: '{name}': output folder '{path.parent}' does not exist")
        return path


def _transfer(fields: _Fields) -> Transfer:
    kinds = [k for k in ("objects", "path") if k in fields.data]
    if len(kinds) != 1:
        raise BadInput(f"{fields.where}: a transfer names exactly one of 'objects' or 'path'")
    map_index = fields.get("map_index", int, 0, lambda v: v >= 0, "a non-negative integer")
    out = fields.file("out", must_exist=False)
    if kinds[0] == "objects":
        return ObjectTransfer(fields.file("objects", must_exist=True), out, map_index)
    mode = fields.get("mode", str, "planned", lambda v: v in MODES, f"one of {', '.join(MODES)}")
    radius = fields.bounded("agent_radius", AGENT_RADIUS, integer=False)
    return PathTransfer(fields.file("path", must_exist=True), out, map_index, mode, float(radius))


def _job(fields: _Fields, defaults: dict[str, Any]) -> Job:
    job_id = fields.get("id", str, check=bool, expected="a non-empty string")
    fields = _Fields(fields.data, f"{fields.where} ('{job_id}')", fields.folder)
    merged = _Fields({**defaults, **fields.data}, fields.where, fields.folder)
    roi = fields.get("roi", list, check=lambda v: bool(v) and all(isinstance(i, str) and i for i in v),
                     expected="a non-empty list of object ids")
    if len(set(roi)) != len(roi):
        raise BadInput(f"{fields.where}: 'roi' lists an object twice")
    preset = merged.get("preset", (str, type(None)), "", expected="a preset name or null") or None
    if preset is not None:
        try:
            load_preset(preset)
        except BadInput as exc:
            raise BadInput(f"{fields.where}: 'preset': {exc}") from None
    raw = fields.get("transfers", list, [], expected="a list")
    transfers = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict):
            raise BadInput(f"{fields.where}: transfers[{i}] is not a JSON object")
        transfers.append(_transfer(_Fields(entry, f"{fields.where}: transfers[{i}]", fields.folder)))
    return Job(job_id, fields.file("target", True), fields.file("reference", True), tuple(roi),
               fields.file("out", False),
               merged.bounded("top_k", TOP_K, integer=True, default=1),
               merged.bounded("seed", SEED, integer=True), preset, tuple(transfers),
               merged.get("places", bool, False, expected="true or false"))


def manifest_from_json(data: Any, path: Path) -> Manifest:
    """Validate parsed manifest JSON; the first problem is a BadInput."""
    source = str(path)
    if not isinstance(data, dict):
        raise BadInput(f"{source}: top level must be a JSON object")
    if data.get("format") != MANIFEST_FORMAT:
        raise BadInput(f"{source}: 'format' is {data.get('format')!r}, expected '{MANIFEST_FORMAT}'")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise BadInput(f"{source}: 'defaults' must be a JSON object")
    unknown = sorted(set(defaults) - set(DEFAULTABLE))
    if unknown:
        raise BadInput(f"{source}: 'defaults' has an unknown setting '{unknown[0]}' "
                       f"(allowed: {', '.join(DEFAULTABLE)})")
    raw = data.get("jobs")
    if not isinstance(raw, list):
        raise BadInput(f"{source}: 'jobs' is missing or not a list")
    jobs = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict):
            raise BadInput(f"{source}: jobs[{i}] is not a JSON object")
        jobs.append(_job(_Fields(entry, f"{source}: jobs[{i}]", path.parent), defaults))
    _check_unique(source, jobs)
    return Manifest(path, tuple(jobs))


def _check_unique(source: str, jobs: Sequence[Job]) -> None:
    ids = Counter(j.id for j in jobs)
    twice = [i for i, n in ids.items() if n > 1]
    if twice:
        raise BadInput(f"{source}: job id '{twice[0]}' is used twice")
    written = Counter(p.resolve() for j in jobs for p in j.outputs)
    clash = [p for p, n in written.items() if n > 1]
    if clash:
        raise BadInput(f"{source}: output '{clash[0]}' is written by two jobs (or twice by one)")
    read = {p.resolve() for j in jobs for p in j.inputs}
    overwritten = sorted(read & set(written))
    if overwritten:
        raise BadInput(f"{source}: '{overwritten[0]}' is both an input and an output")


def read_manifest(path: str | os.PathLike) -> Manifest:
    """Read and validate a manifest file (docs/formats.md §9)."""
    p = Path(path)
    return manifest_from_json(read_json(p), p)
