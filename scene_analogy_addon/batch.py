"""Headless batch: find an analogy in a .blend, transfer props and an agent path, save, report.

    blender -b rooms.blend --python batch.py -- --target-collection A --roi Desk,Chair \\
        --reference-collection B --transfer-objects Book,Laptop --transfer-path Agent \\
        --out result.blend --report report.json
    python batch.py -- --input rooms.blend ...          # the same with the bpy module

``--input`` opens a file first (optional under ``blender -b rooms.blend``).
The maps are every analogous place of the RoI, as in the panel; transfers
dress every one of them (``--map-index all``, the default) or the listed ones
(``--map-index 0,2``), one copy per map, each listed in the report. The rooms
are made by the same rule as in the panel (``rooms``: objects marked "leave
out" and earlier results are left out, nothing else), so the same file and
flags give the same maps; ``--leave-out`` marks objects as the panel's
checkbox does. Exit status (``EXIT_CODES``, also in ``--help``):
0 done; 1 internal error (the estimator failed by a bug); 2 bad input (one
line on stderr naming the problem); 3 no analogy found while transfers were
asked for. On any non-zero exit no output file is written. Before the script
exits it unregisters what it registered (and, under the PyPI bpy module, the
enabled extension it used), then leaves through ``compat.exit_process``: the
bpy modules of Blender 4.2 and 4.5 crash or hang at exit otherwise, and a
pipeline must see the status the batch reports.

``--manifest jobs.json [--jobs P] [--shard K/N]`` runs many such runs, each
job's flags listed in a ``scene-analogy.blend-manifest/1`` file, P at a time
(each its own Blender process), skipping jobs whose outputs are newer than
their ``--input`` (resumable); the manifest's shards, done test and report
come from ``core.batch`` (docs/formats.md §7). The feature cache
(``--cache-dir``, default the extension's user cache folder) lets runs on
the same rooms reuse the descriptors.

Run as a script, this file finds its package in one of two ways, and never
changes ``sys.path``: an enabled Scene Analogy extension (its installed copy is
used), else the folder above this file, the extension's source tree, loaded as
a package by path (``importlib``), which needs scipy importable (the venv's
Python, or a Blender with the extension installed, whose wheel brings it).
"""
from __future__ import annotations

import argparse
import functools
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

PACKAGE_ID = "scene_analogy"
REPORT_FORMAT = "scene-analogy.batch-report/1"
EXIT_BAD_INPUT, EXIT_UNMAPPABLE, EXIT_INTERNAL = 2, 3, 1
EXIT_CODES = ((0, "done (also when no map was found and nothing was to be transferred)"),
              (EXIT_INTERNAL, "internal error: the estimator or Blender failed by a bug; nothing written"),
              (EXIT_BAD_INPUT, "bad input: one line on stderr names the problem; nothing written"),
              (EXIT_UNMAPPABLE, "no analogy found although transfers were asked for; nothing written"))


def script_arguments(argv: Sequence[str]) -> list[str]:
    """The arguments after ``--`` (Blender's own come before it); all of them when there is none."""
    argv = list(argv)
    return argv[argv.index("--") + 1:] if "--" in argv else argv[1:]


def _installed_package() -> str | None:
    """The module name of an enabled Scene Analogy extension (``bl_ext.<repo>.scene_analogy``)."""
    import bpy  # noqa: PLC0415

    return next((name for name in bpy.context.preferences.addons.keys()
                 if name.startswith("bl_ext.") and name.rpartition(".")[2] == PACKAGE_ID), None)


def _load_source_tree() -> str:
    """Import the extension's source tree (the folder above this file) as a package, by path, and register it."""
    import importlib.util  # noqa: PLC0415

    root = Path(__file__).resolve().parent.parent
    spec = importlib.util.spec_from_file_location(PACKAGE_ID, root / "__init__.py",
                                                  submodule_search_locations=[str(root)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[PACKAGE_ID] = module
    try:
        spec.loader.exec_module(module)
    except ModuleNotFoundError as exc:
        del sys.modules[PACKAGE_ID]
        raise SystemExit(f"error: cannot load Scene Analogy from {root}: {exc}; run with the project's "
                         "Python environment, or install the extension in Blender first") from None
    module.register()
    return PACKAGE_ID


def _release(package: str, registered_here: bool, compat) -> None:
    """Unregister before the interpreter exits, so that the exit status is the batch's own.

    What this script registered (the source tree) is unregistered; an enabled
    extension is disabled for this process only (its preferences are kept) when
    running in the bpy module, whose 4.5 version hangs at exit while an add-on
    is registered.
    """
    if registered_here:
        sys.modules[package].unregister()
    elif compat.running_as_module():
        import addon_utils  # noqa: PLC0415

        addon_utils.disable(package, default_set=False)


def _script_main() -> None:
    """Run the batch of the installed extension, else of the source tree; exit with its status."""
    import importlib  # noqa: PLC0415

    package = _installed_package()
    registered_here = package is None
    if registered_here:
        package = _load_source_tree()
    compat = importlib.import_module(f"{package}.scene_analogy_addon.compat")
    try:
        status = importlib.import_module(f"{package}.scene_analogy_addon.batch").main(script_arguments(sys.argv))
    except SystemExit as exc:  # --help; the status and message Python would give it
        status = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
    finally:
        _release(package, registered_here, compat)
    compat.exit_process(status)


if __name__ == "__main__":  # run as a script: hand over to the package's copy of this module
    _script_main()

import bpy  # noqa: E402 - below the script hand-over, which must not need the package

from ..core import (
    ALL_MAPS,
    DEFAULT_MODE,
    FAILED,
    MODES,
    SEED,
    SKIPPED,
    SURFACE_SAMPLES,
    TOP_K,
    BadInput,
    JobOutcome,
    Shard,
    manifest_report,
    outcome_line,
    outputs_current,
    parse_id_list,
    parse_map_selection,
    read_json,
    require_distinct_places,
    resolve_map_selection,
    run_in_threads,
    write_json_atomic,
)
from . import analogy, job, preferences
from .export import IGNORE_PROPERTY, object_of


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one ``BadInput`` line instead of a usage dump."""

    def error(self, message: str):
        raise BadInput(f"arguments: {message}")


def parser() -> argparse.ArgumentParser:
    epilog = "exit status:\n" + "\n".join(f"  {code}  {meaning}" for code, meaning in EXIT_CODES)
    p = _Parser(prog="batch.py", description="Scene Analogy headless batch: find every analogous place of a "
                "region of interest, dress each with props and an agent path, save, report.",
                epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--input", help="the .blend to open first (default: the file Blender opened)")
    p.add_argument("--scene", help="the scene holding the target room (default: the active one)")
    p.add_argument("--target-collection", help="the target room (default: the scene without the reference)")
    p.add_argument("--roi", required=True, help="region-of-interest object names, comma-separated "
                                                "('\\,' for a comma in a name)")
    ref = p.add_mutually_exclusive_group(required=True)
    ref.add_argument("--reference-collection", help="the reference room, a collection of the scene")
    ref.add_argument("--reference-scene", help="the reference room, another scene of the file")
    p.add_argument("--leave-out", default="", help="objects to mark 'leave out of both rooms' before the run, "
                                                   "comma-separated: the panel's checkbox (kept in --out)")
    p.add_argument("--transfer-objects", default="", help="props to place, comma-separated, once per chosen map")
    p.add_argument("--transfer-path", default="", help="an animated object whose path to transfer, "
                                                       "once per chosen map")
    p.add_argument("--path-mode", choices=MODES, default=DEFAULT_MODE,
                   help="direct: every keyframe through the map; planned: waypoints joined by collision-free "
                        f"paths on the reference floor (default: {DEFAULT_MODE})")
    p.add_argument("--grouping", choices=("assets", "objects"), default="assets",
                   help="what makes one object: an asset (a hierarchy, a collection instance or a set of "
                        "geometry-nodes instances; the default) or every object on its own")
    p.add_argument("--top-k", type=int, default=TOP_K.default,
                   help=f"analogous places to find at most, {TOP_K.minimum}-{TOP_K.maximum} (default: {TOP_K.default})")
    p.add_argument("--map-index", default=ALL_MAPS,
                   help="the maps transfers use: 'all' (default: every place found) or indices, comma-separated "
                        "(0: the best map); checked against --top-k before the run")
    p.add_argument("--seed", type=int, default=SEED.default,
                   help=f"random seed: same inputs and seed, same maps (default: {SEED.default})")
    p.add_argument("--preset", default=None, help="estimator preset name of presets/, or a preset .json path "
                                                  "(default: default)")
    p.add_argument("--surface-samples", type=int, default=SURFACE_SAMPLES.default,
                   help=f"points sampled per object surface, {SURFACE_SAMPLES.minimum}-{SURFACE_SAMPLES.maximum} "
                        f"(default: {SURFACE_SAMPLES.default})")
    p.add_argument("--cache-dir", default=None,
                   help="feature cache folder (default: the extension's user cache folder when installed)")
    p.add_argument("--out", required=True, help="the result .blend to write")
    p.add_argument("--report", help="the JSON report to write (docs/formats.md §7)")
    return p


@dataclass(frozen=True)
class Checked:
    """The flags checked before anything runs."""

    options: analogy.Options
    maps: tuple[int, ...] | None        # None: all found


def check_flags(args: argparse.Namespace) -> Checked:
    """Every flag that can be checked without the file or a run; ``BadInput`` names the first bad one."""
    TOP_K.check(args.top_k)
    SEED.check(args.seed)
    SURFACE_SAMPLES.check(args.surface_samples)
    cache_dir = args.cache_dir or preferences.user_cache_folder()
    return Checked(analogy.Options(surface_samples=args.surface_samples, preset=args.preset,
                                   cache_dir=cache_dir),
                   parse_map_selection(args.map_index, args.top_k))


def _objects(names: str, what: str) -> list[bpy.types.Object]:
    found = []
    for name in parse_id_list(names):
        obj = object_of(name)
        if obj is None:
            raise BadInput(f"{what}: there is no object named '{name}' in {bpy.data.filepath or 'the file'}")
        found.append(obj)
    return found


def _output_path(text: str | None, what: str) -> Path | None:
    if text is None:
        return None
    path = Path(text).resolve()
    if not path.parent.is_dir():
        raise BadInput(f"{what}: output folder '{path.parent}' does not exist")
    return path


def _configure(settings, args: argparse.Namespace) -> None:
    if args.reference_scene is not None:
        if args.reference_scene not in bpy.data.scenes:
            raise BadInput(f"--reference-scene: there is no scene named '{args.reference_scene}'")
        settings.reference_mode = "SCENE"
        settings.reference_scene = bpy.data.scenes[args.reference_scene]
    else:
        if args.reference_collection not in bpy.data.collections:
            raise BadInput(f"--reference-collection: there is no collection named '{args.reference_collection}'")
        settings.reference_mode = "COLLECTION"
        settings.reference_collection = bpy.data.collections[args.reference_collection]
    if args.target_collection is not None:
        if args.target_collection not in bpy.data.collections:
            raise BadInput(f"--target-collection: there is no collection named '{args.target_collection}'")
        settings.target_collection = bpy.data.collections[args.target_collection]
    settings.top_k = args.top_k
    settings.seed = args.seed
    settings.grouping = args.grouping.upper()


class _Unmappable(Exception):
    """No map was found, but transfers were asked for."""


def run_batch(args: argparse.Namespace) -> tuple[int, dict[str, Any]]:
    """Do the whole batch on the open file; returns (exit status, report)."""
    clock = time.perf_counter
    start = clock()
    flags = check_flags(args)
    out, report_path = _output_path(args.out, "--out"), _output_path(args.report, "--report")
    if args.input is not None:
        source = Path(args.input).resolve()
        if not source.is_file():
            raise BadInput(f"--input: '{source}' does not exist")
        try:
            bpy.ops.wm.open_mainfile(filepath=str(source))
        except RuntimeError as exc:   # not a .blend, or one Blender cannot read
            raise BadInput(f"--input: '{source}' cannot be opened ({' '.join(str(exc).split())})") from None
    elif not bpy.data.filepath:
        raise BadInput("no input file: pass --input rooms.blend (or run blender -b rooms.blend ...)")
    if args.scene is not None and args.scene not in bpy.data.scenes:
        raise BadInput(f"--scene: there is no scene named '{args.scene}'")
    scene = bpy.data.scenes[args.scene] if args.scene else bpy.context.scene
    with bpy.context.temp_override(scene=scene, view_layer=scene.view_layers[0]):
        context = bpy.context
        settings = scene.scene_analogy
        _configure(settings, args)
        roi = _objects(args.roi, "--roi")
        left_out = _objects(args.leave_out, "--leave-out")
        props = _objects(args.transfer_objects, "--transfer-objects")
        agents = _objects(args.transfer_path, "--transfer-path")
        if len(agents) > 1:
            raise BadInput("--transfer-path takes one object")
        for obj in left_out:
            obj[IGNORE_PROPERTY] = True
        t0 = clock()
        prepared = analogy.prepare_find(context, roi, flags.options)
        t1 = clock()
        outcome = job.run(prepared.request)
        notes = analogy.apply_outcome(prepared, outcome)
        t2 = clock()
        est = outcome.estimate
        report: dict[str, Any] = {
            "format": REPORT_FORMAT, "input": bpy.data.filepath, "output": str(out),
            "scene": scene.name, "roi": prepared.roi, "reference": prepared.reference.label(),
            "status": est.status, "chosen_maps": [],
            "maps": [{"cost": m.cost, "matches": m.matches, "affine": {"A": m.A.tolist(), "b": m.b.tolist()}}
                     for m in est.maps],
            "transferred": {"objects": [], "path": []}, "warnings": notes,
        }
        if est.status != "mapped" and (props or agents):
            why = f" ({'; '.join(notes)})" if notes else ""
            raise _Unmappable(f"no analogy of {', '.join(prepared.roi)} found in the reference "
                              f"{prepared.reference.label()}: nothing transferred{why}")
        if est.status == "mapped":
            chosen = resolve_map_selection(flags.maps, len(est.maps))
            require_distinct_places(est.maps, chosen, name=lambda i: f"--map-index {i}")
            report["chosen_maps"] = list(chosen)
            if props:
                report["transferred"]["objects"] = [
                    w.to_json() for w in analogy.transfer_props(context, props, flags.options, chosen)]
            if agents:
                report["transferred"]["path"] = [
                    w.to_json() for w in analogy.transfer_agent(context, agents[0], args.path_mode, flags.options,
                                                                chosen)]
        t3 = clock()
    try:
        bpy.ops.wm.save_as_mainfile(filepath=str(out), copy=True)
    except RuntimeError as exc:   # a read-only folder, a full disk
        raise BadInput(f"--out: '{out}' cannot be written ({' '.join(str(exc).split())})") from None
    report["timing_s"] = {"export": round(t1 - t0, 4), "estimate": round(t2 - t1, 4),
                          "estimator": est.timing_s, "transfer": round(t3 - t2, 4),
                          "total": round(clock() - start, 4)}
    if report_path is not None:
        write_json_atomic(report_path, report)
    return 0, report


# ----------------------------------------------------------------------------------------
# --manifest: many runs of this script (docs/formats.md §7, manifests)
# ----------------------------------------------------------------------------------------

BLEND_MANIFEST_FORMAT = "scene-analogy.blend-manifest/1"
EXIT_JOBS_FAILED = 4


@dataclass(frozen=True)
class BlendJob:
    """One run of this script: its flags, run in the manifest's folder."""

    id: str
    args: tuple[str, ...]
    folder: Path
    inputs: tuple[Path, ...]
    outputs: tuple[Path, ...]


def manifest_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="batch.py --manifest", description="Scene Analogy: the runs of a manifest")
    p.add_argument("--manifest", required=True, help="a scene-analogy.blend-manifest/1 file")
    p.add_argument("--jobs", type=int, default=1, help="runs at once, each its own Blender (default 1)")
    p.add_argument("--shard", default="1/1", help="K/N: every N-th job starting at the K-th")
    p.add_argument("--cache-dir", default=None, help="feature cache folder passed to every run")
    p.add_argument("--report", help="JSON summary of every job of the shard")
    return p


def read_blend_manifest(path: Path) -> list[BlendJob]:
    """The jobs of a manifest, each job's flags checked as this script checks them."""
    data = read_json(path)
    if not isinstance(data, dict) or data.get("format") != BLEND_MANIFEST_FORMAT:
        raise BadInput(f"{path}: not a '{BLEND_MANIFEST_FORMAT}' manifest")
    if not isinstance(data.get("jobs"), list):
        raise BadInput(f"{path}: 'jobs' is missing or not a list")
    jobs, seen = [], set()
    for i, entry in enumerate(data["jobs"]):
        where = f"{path}: jobs[{i}]"
        if not isinstance(entry, dict) or not isinstance(entry.get("id"), str) or not entry["id"] \
                or not isinstance(entry.get("args"), list) or not all(isinstance(a, str) for a in entry["args"]):
            raise BadInput(f"{where}: a job is {{'id': a non-empty string, 'args': a list of flags}}")
        where = f"{where} ('{entry['id']}')"
        if entry["id"] in seen:
            raise BadInput(f"{where}: the id is used twice")
        seen.add(entry["id"])
        try:
            args = parser().parse_args(entry["args"])
            check_flags(args)
        except BadInput as exc:
            raise BadInput(f"{where}: {exc}") from None
        if args.input is None:
            raise BadInput(f"{where}: '--input' is required in a manifest")
        inputs = (path.parent / args.input,)
        outputs = tuple(path.parent / p for p in (args.out, args.report) if p is not None)
        if not inputs[0].is_file():
            raise BadInput(f"{where}: --input '{args.input}' does not exist")
        for out in outputs:
            if not out.parent.is_dir():
                raise BadInput(f"{where}: output folder '{out.parent}' does not exist")
        jobs.append(BlendJob(entry["id"], tuple(entry["args"]), path.parent, inputs, outputs))
    return jobs


def self_command() -> list[str]:
    """How to run this script again: the Blender binary in background mode, or this Python
    with the bpy module."""
    script = str(Path(__file__).resolve())
    if bpy.app.binary_path:
        return [bpy.app.binary_path, "-b", "--python", script, "--"]
    return [sys.executable, script, "--"]


def run_blend_job(command: list[str], extra: list[str], job: BlendJob) -> JobOutcome:
    """One run as a subprocess; its exit status becomes the outcome (EXIT_CODES)."""
    start = time.perf_counter()
    done = subprocess.run([*command, *job.args, *extra], cwd=job.folder, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    last = (done.stderr.strip().splitlines() or done.stdout.strip().splitlines() or [""])[-1]
    if done.returncode == 0:
        return JobOutcome(job.id, "done", seconds)
    if done.returncode == EXIT_UNMAPPABLE:
        return JobOutcome(job.id, "unmappable", seconds, last.removeprefix("error: "))
    return JobOutcome(job.id, FAILED, seconds, last.removeprefix("error: ") or f"exit {done.returncode}")


def run_manifest(args: argparse.Namespace) -> int:
    """Every job of the shard not done yet, ``--jobs`` at a time; returns the exit status."""
    start = time.perf_counter()
    if args.jobs < 1:
        raise BadInput(f"--jobs must be at least 1, got {args.jobs}")
    shard = Shard.parse(args.shard)
    report_path = _output_path(args.report, "--report")
    jobs = shard.select(read_blend_manifest(Path(args.manifest).resolve()))
    done = {j.id for j in jobs if outputs_current(j.inputs, j.outputs)}
    for j in jobs:
        if j.id in done:
            print(outcome_line(JobOutcome(j.id, SKIPPED, 0.0, "done by an earlier run")), flush=True)
    extra = ["--cache-dir", str(Path(args.cache_dir).resolve())] if args.cache_dir else []
    ran = run_in_threads([j for j in jobs if j.id not in done],
                         functools.partial(run_blend_job, self_command(), extra), args.jobs,
                         lambda o: print(outcome_line(o), flush=True))
    by_id = {o.id: o for o in ran}
    outcomes = [by_id.get(j.id) or JobOutcome(j.id, SKIPPED, 0.0, "done by an earlier run") for j in jobs]
    if report_path is not None:
        write_json_atomic(report_path, manifest_report(args.manifest, str(shard), args.jobs, outcomes,
                                                       time.perf_counter() - start))
    failed = [o for o in outcomes if o.status == FAILED]
    for o in failed:
        print(f"error: job '{o.id}': {o.message}", file=sys.stderr)
    return EXIT_JOBS_FAILED if failed else 0


def main(argv: Sequence[str]) -> int:
    """Parse ``argv`` (script arguments, after ``--``), run, print one line; returns the exit status."""
    if "--manifest" in argv:
        try:
            return run_manifest(manifest_parser().parse_args(list(argv)))
        except BadInput as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        status, report = run_batch(parser().parse_args(list(argv)))
    except BadInput as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except _Unmappable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_UNMAPPABLE
    except job.JobError as exc:  # the estimator's bug: its traceback is printed already
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    except Exception as exc:  # one line for the user; the traceback helps a bug report
        import traceback  # noqa: PLC0415

        traceback.print_exc()
        print(f"error: internal error: {exc.__class__.__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    moved = len(report["transferred"]["objects"]) + len(report["transferred"]["path"])
    best = f"best cost {report['maps'][0]['cost']:.3f}" if report["maps"] else "unmappable"
    print(f"{report['status']}: {len(report['maps'])} map(s), {best}; {moved} object(s) written "
          f"to {report['output']} in {report['timing_s']['total']:.1f} s")
    return status


