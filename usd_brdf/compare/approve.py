"""Batch approvals: every entry of a manifest rendered and compared on Dask.

A manifest (TOML; paths relative to it)::

    [defaults]                      # any entry key; entries override
    res = [512, 512]
    spp = 64
    thresholds = "approval.toml"

    [[entry]]
    name = "silk_closeup"           # a folder name under --out
    scene = "shots/closeup_bound.usda"
    camera = "/Shot/Camera"
    photo = "plates/closeup.jpg"

    [[entry]]
    name = "wool_wide"
    material = "assets/wool/wool.usda"      # published material + shot + prims: bound first
    shot = "shots/wide.usda"
    prims = ["/Shot/Geo/Suit"]
    photo = "plates/wide.exr"
    exposure_match = "frame"
    rois = ["lapel=400,300,200,200"]

Entry keys: ``scene`` or ``material`` + ``shot`` + ``prims``; ``photo``; optional
``camera``, ``res``, ``spp``, ``seed``, ``max_depth``, ``models`` (material path =
model name), ``photo_colorspace``, ``exposure_match``, ``rois``, ``mask``,
``thresholds``, ``display``, ``view``.

Each entry is one Dask task (a LocalCluster by default, ``--scheduler`` for an
existing one): bind if needed, render, compare into ``OUT/NAME/``. An entry whose
inputs are unchanged since its last run (the sha256 of the scene digest, the photo,
the thresholds file, the settings and the usd_brdf version, kept in
``OUT/NAME/inputs.json``) is skipped. ``OUT/index.html`` links every report and
``OUT/summary.json`` lists the verdicts; the exit status is 0 when every entry passes,
10 when the worst is a warning, 11 when any fails, 3 when an entry could not run.

The manifest is read through :func:`usd_brdf.readers.read_toml` (a regular file of at most
1 MiB). Every file an entry reads (its paths, and everything the scene, shot and material
name: layers, payloads, tables, textures) must lie under the *confine* folders, symlinks
followed: by default the manifest's folder; ``approve --confine DIR`` (repeatable) names
them instead, e.g. ``--confine . --confine /shows/plates`` to widen it. A path outside is
an error before it is opened.
"""

from __future__ import annotations

import hashlib
import html
import json
import os
from pathlib import Path

from ..atomic import write_bytes_atomic
from . import CompareError, load_toml
from .approval_report import ApprovalReport
from .verdicts import worst

ENTRY_KEYS = {"name", "scene", "material", "shot", "prims", "photo", "camera", "res", "spp", "seed", "max_depth",
              "models", "photo_colorspace", "exposure_match", "rois", "mask", "thresholds", "display", "view"}
PATH_KEYS = ("scene", "material", "shot", "photo", "mask", "thresholds")


def load_manifest(path: str | os.PathLike, confine=None) -> list[dict]:
    """The manifest's entries, defaults applied, paths made absolute, every key checked; each
    entry's paths must be regular files under ``confine`` (default: the manifest's folder),
    recorded in the entry as ``confine``."""
    path = Path(path)
    data = load_toml(path, "manifest")
    roots = [str(Path(d).resolve()) for d in (confine or [path.resolve().parent])]
    for root in roots:
        if not Path(root).is_dir():
            raise CompareError(f"--confine {root}: not a folder")
    defaults = data.get("defaults", {})
    entries = data.get("entry", [])
    if not entries:
        raise CompareError(f"{path}: no [[entry]] tables")
    out, names = [], set()
    for k, raw in enumerate(entries):
        entry = {**defaults, **raw}
        where = f"{path}: entry {k + 1} ({entry.get('name', '?')})"
        unknown = set(entry) - ENTRY_KEYS
        if unknown:
            raise CompareError(f"{where}: unknown key(s) {sorted(unknown)}")
        name = entry.get("name")
        if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
            raise CompareError(f"{where}: name: expected a folder name, found {name!r}")
        if name in names:
            raise CompareError(f"{where}: name {name!r} is used twice")
        names.add(name)
        if "photo" not in entry:
            raise CompareError(f"{where}: photo is missing")
        if ("scene" in entry) == ("material" in entry):
            raise CompareError(f"{where}: give either scene, or material with shot and prims")
        if "material" in entry and not ("shot" in entry and entry.get("prims")):
            raise CompareError(f"{where}: material needs shot and prims")
        for key in PATH_KEYS:
            if key in entry:
                entry[key] = _entry_path(where, key, entry[key], path.parent, roots)
        entry["confine"] = roots
        res = entry.get("res", [512, 512])
        if not (isinstance(res, list) and len(res) == 2 and all(isinstance(v, int) and 0 < v <= 16384 for v in res)):
            raise CompareError(f"{where}: res: expected [width, height], found {res!r}")
        entry["res"] = res
        out.append(entry)
    return out


def _entry_path(where: str, key: str, value, folder: Path, roots: list[str]) -> str:
    """An entry's path made absolute (relative to the manifest), checked to be a regular file
    whose real location lies under one of ``roots``; nothing is opened."""
    import stat

    from ..readers import file_kind

    if not isinstance(value, str) or not value:
        raise CompareError(f"{where}: {key}: expected a path, found {value!r}")
    anchored = Path(os.path.normpath(folder.absolute() / value))
    real = anchored.resolve()
    if not any(real.is_relative_to(r) for r in roots):
        raise CompareError(f"{where}: {key}: {value} resolves to {real}, outside the confine folders "
                           f"{' '.join(roots)} (widen them with --confine)")
    try:
        mode = os.stat(real).st_mode
    except OSError:
        raise CompareError(f"{where}: {key}: {real} not found") from None
    if not stat.S_ISREG(mode):
        raise CompareError(f"{where}: {key}: {real} is {file_kind(mode)}, not a regular file")
    return str(real)


def inputs_digest(entry: dict, scene_path: str) -> str:
    """What decides an entry's outcome: scene, photo, thresholds, settings, code version."""
    from .. import __version__
    from ..render.render import scene_digest
    from .images import file_digest

    h = hashlib.sha256()
    h.update(scene_digest(scene_path).encode())
    for key in ("photo", "mask", "thresholds"):
        if entry.get(key):
            h.update(file_digest(Path(entry[key])).encode())
    settings = {k: v for k, v in entry.items() if k not in PATH_KEYS and k != "confine"}
    h.update(json.dumps(settings, sort_keys=True).encode())
    h.update(__version__.encode())
    return h.hexdigest()


def run_entry(entry: dict, out_dir: str) -> dict:
    """Bind (if needed), render and compare one entry; its summary row. Runs on a Dask worker."""
    from ..models import get_model
    from ..render.distributed import undo_nanny_malloc_trim
    from ..render.files import render_to_file
    from ..render.scene_files import check_scene_files
    from ..render.tracer import RenderSettings
    from ..usd.bind import bind
    from .compare import compare

    undo_nanny_malloc_trim()            # a `dask worker` started by hand (its nanny's malloc setting)
    folder = Path(out_dir) / entry["name"]
    folder.mkdir(parents=True, exist_ok=True)
    confine = entry.get("confine")
    scene = entry.get("scene")
    if scene is None:
        check_scene_files(entry["shot"], confine)
        check_scene_files(entry["material"], confine)
        scene = str(bind(entry["shot"], entry["material"], list(entry["prims"]), folder / "bind.usda"))
        confine = confine and [*confine, str(folder.resolve())]      # the override bind wrote
    check_scene_files(scene, confine)
    digest = inputs_digest(entry, scene)
    record = folder / "inputs.json"
    report_json = folder / "report" / "report.json"
    if record.is_file() and report_json.is_file() and json.loads(record.read_text()).get("digest") == digest:
        return _row_from(entry["name"], ApprovalReport.read(report_json), "unchanged")
    overrides = {k: get_model(v) for k, v in (entry.get("models") or {}).items()}
    settings = RenderSettings(entry["res"][0], entry["res"][1], int(entry.get("spp", 64)), int(entry.get("seed", 0)),
                              int(entry.get("max_depth", 8)), threads=1)
    render_path = folder / "render.exr"
    result = render_to_file(scene, render_path, settings, camera=entry.get("camera"), overrides=overrides,
                            confine=confine)
    report = compare(render_path, entry["photo"], folder / "report", photo_colorspace=entry.get("photo_colorspace"),
                     mask=entry.get("mask"), rois=list(entry.get("rois", [])),
                     exposure_match=entry.get("exposure_match", "none"), display=entry.get("display"),
                     view=entry.get("view"), thresholds=entry.get("thresholds"), title=entry["name"])
    write_bytes_atomic(record, json.dumps({"digest": digest}).encode())
    return {**_row_from(entry["name"], report, "rendered"), "render_s": round(result.seconds, 2)}


def _row_from(name: str, report: ApprovalReport, status: str) -> dict:
    """An entry's summary row from its report: the verdict, why (every region's reasons), the metrics."""
    reasons = [f"{region}: {why}" for region, r in report.regions.items() for why in r.reasons]
    return {"name": name, "verdict": report.verdict, "status": status, "report": f"{name}/report/report.html",
            "reasons": reasons, "flip_mean": report.frame.metrics.flip_mean,
            "de2000_mean": report.frame.metrics.de2000_mean}


def approve(manifest: str | os.PathLike, out: str | os.PathLike, scheduler: str | None = None,
            workers: int | None = None, confine=None) -> dict:
    """Run every entry on Dask; write ``summary.json`` and ``index.html``; return the summary.
    ``confine``: the folders entries may read from (default: the manifest's folder)."""
    from ..render.distributed import dask_client

    entries = load_manifest(manifest, confine)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with dask_client(scheduler, workers, tasks=len(entries)) as client:
        futures = [client.submit(run_entry, e, str(out), pure=False, key=f"approve-{e['name']}") for e in entries]
        rows = [_row(entry, future) for entry, future in zip(entries, futures)]
    summary = {"manifest": str(Path(manifest).resolve()), "verdict": worst(r["verdict"] for r in rows),
               "entries": rows}
    write_bytes_atomic(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
    write_bytes_atomic(out / "index.html", _index_html(summary).encode())
    return summary


def _row(entry: dict, future) -> dict:
    """An entry's summary row; a worker's failure is reported and the batch goes on."""
    try:
        return future.result()
    except CompareError as exc:
        return {"name": entry["name"], "verdict": "error", "status": "error", "error": str(exc)}
    except Exception as exc:      # noqa: BLE001
        return {"name": entry["name"], "verdict": "error", "status": "error", "error": f"{type(exc).__name__}: {exc}"}


def _index_html(summary: dict) -> str:
    from .report import VERDICT_COLOUR

    e = html.escape
    colours = {**VERDICT_COLOUR, "error": "#8e24aa"}
    rows = []
    for r in summary["entries"]:
        link = f"<a href='{e(r['report'])}'>report</a>" if r.get("report") else e(r.get("error", ""))
        metrics = (f"{r['flip_mean']:.4f}" if "flip_mean" in r else "-", f"{r['de2000_mean']:.3f}"
                   if "de2000_mean" in r else "-")
        rows.append(f"<tr><td>{e(r['name'])}</td><td style='color:{colours[r['verdict']]};font-weight:bold'>"
                    f"{e(r['verdict'])}</td><td>{e(r['status'])}</td><td>{metrics[0]}</td><td>{metrics[1]}</td>"
                    f"<td>{link}</td></tr>")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Approvals: {e(summary['verdict'])}</title>
<style>body {{ font-family: system-ui, sans-serif; margin: 24px; background: #181818; color: #e8e8e8; }}
a {{ color: #9cdcfe; }} table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #444; padding: 4px 10px; }}
</style></head><body>
<h1>Approvals: <span style="color:{colours[summary['verdict']]}">{e(summary['verdict'].upper())}</span></h1>
<p>{e(summary['manifest'])}</p>
<table id="entries"><tr><th>entry</th><th>verdict</th><th>run</th><th>FLIP mean</th><th>&Delta;E00 mean</th>
<th>report</th></tr>{''.join(rows)}</table>
</body></html>
"""
