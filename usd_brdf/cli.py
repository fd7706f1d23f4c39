"""The ``usd-brdf`` command: one subcommand per pipeline stage.

Exit codes (the same for every subcommand):

==== =====================================================
0    success
2    usage error (bad or missing arguments)
3    bad input: a file or value that fails its contract
4    acquire: interrupted (device silent, link lost); --resume continues
5    acquire: the journal could not be made durable
6    acquire: the device reported a fault a retry will not cure
==== =====================================================

An expected error prints one line, ``usd-brdf: error: <message>``, with no
traceback; ``--debug`` shows the traceback. Angles on the command line are degrees.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import __version__
from .errors import UsdBrdfError

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_BAD_INPUT = 3
EXIT_INTERRUPTED = 4   # acquire: the device stopped answering or the link went; --resume continues
EXIT_STORAGE = 5       # acquire: the journal could not be made durable; nothing more was accepted
EXIT_DEVICE = 6        # acquire: the device reported a fault that a retry will not cure


# --- table -------------------------------------------------------------------------


def _angle_pair(text: str) -> tuple[float, float]:
    """``THETA,PHI`` in degrees -> radians; theta must lie in [0, 90]."""
    try:
        theta, phi = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected THETA,PHI in degrees, got {text!r}") from None
    if not 0.0 <= theta <= 90.0:
        raise argparse.ArgumentTypeError(f"theta = {theta} deg outside [0, 90]")
    if not np.isfinite(phi):
        raise argparse.ArgumentTypeError(f"phi = {phi} deg is not finite")
    return np.radians(theta), np.radians(phi)


def cmd_table_info(args: argparse.Namespace) -> int:
    from .table.formats import format_of, read_table
    from .table.summary import format_summary, summarize

    table = read_table(args.file)
    summary = summarize(table, albedo=not args.no_albedo)
    if args.json:
        print(json.dumps({"file": str(args.file), "format": format_of(args.file), **summary}, indent=2))
    else:
        print(format_summary(f"{args.file} ({format_of(args.file)})", summary))
    return EXIT_OK


def cmd_table_convert(args: argparse.Namespace) -> int:
    from .table.formats import ISOTROPIC_FORMATS, format_of, read_table, refuse_isotropizing, write_table

    fmt = format_of(args.output)  # fail on an unknown extension before reading anything
    table = read_table(args.input)
    if args.reciprocal:
        table = table.reciprocal()
        before = table.provenance.get("reciprocal", {}).get("error_before", 0.0)
        print(f"reciprocal part taken: reciprocity error {before:.4g} -> {table.reciprocity_error():.2g}")
    if not args.isotropize:
        refuse_isotropizing(table, args.output, fmt)           # before anything else is said or written
    table = _energy(table, args.energy, str(args.output))
    write_table(table, args.output, isotropize=True)
    written = ISOTROPIC_FORMATS.get(fmt, table.parameterization)
    print(f"wrote {args.output} ({fmt}, {written}" + (f", resampled from {table.parameterization}"
                                                     if written != table.parameterization else "") + ")")
    return EXIT_OK


def _energy_option(parser) -> None:
    parser.add_argument("--energy", choices=("warn", "clamp"), default="warn",
                        help="a directional albedo above 1.02: warn (default), or clamp the incident rows to 1 "
                             "(recorded in the provenance)")


def _energy(table, mode: str, what: str):
    """``table`` checked for energy gain: a one-line warning, or with ``clamp`` the rows scaled to 1."""
    from .table.energy import check_energy, clamp_energy

    check = check_energy(table)
    if not check.gains:
        return table
    if mode == "clamp":
        table, rows = clamp_energy(table, check)
        print(f"energy: directional albedo {check.worst:.3f} at {check.where()}; {rows} incident row(s) scaled "
              f"to albedo 1 (--energy clamp)")
        return table
    print(check.warning(what), file=sys.stderr)
    return table


def cmd_table_eval(args: argparse.Namespace) -> int:
    from .frames import spherical_to_direction
    from .table.formats import read_table

    table = read_table(args.file)
    wi = spherical_to_direction(*args.wi)
    wo = spherical_to_direction(*args.wo)
    f = table.eval(wi, wo)[0]
    values = "  ".join(f"{c} {v:.6g}" for c, v in zip(table.channels, f))
    line = f"f = {values} 1/sr (no cosine)"
    if table.confidence is not None:
        line += f"  confidence {float(table.confidence_at(wi, wo)[0]):.3g}"
    print(line)
    return EXIT_OK


def _add_table(sub) -> None:
    table = sub.add_parser("table", help="inspect, convert and evaluate BRDF table files")
    tsub = table.add_subparsers(dest="table_command", required=True, metavar="COMMAND")

    info = tsub.add_parser("info", help="summarise a table file (.exr, .binary, .mbsdf)")
    info.add_argument("file")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.add_argument("--no-albedo", action="store_true", help="skip the directional-albedo integration")
    info.set_defaults(func=cmd_table_info)

    conv = tsub.add_parser("convert", help="convert between .exr, .binary (MERL) and .mbsdf by extension")
    conv.add_argument("input")
    conv.add_argument("output")
    conv.add_argument("--reciprocal", action="store_true",
                      help="store (f(wi,wo) + f(wo,wi))/2 instead of the measured, non-reciprocal values")
    conv.add_argument("--isotropize", action="store_true",
                      help="write an anisotropic table's azimuthal average to an isotropic format (MERL, .mbsdf)")
    _energy_option(conv)
    conv.set_defaults(func=cmd_table_convert)

    ev = tsub.add_parser("eval", help="evaluate f(wi, wo) at one pair of directions")
    ev.add_argument("file")
    ev.add_argument("--wi", type=_angle_pair, required=True, metavar="THETA,PHI",
                    help="incident direction (toward the light), degrees")
    ev.add_argument("--wo", type=_angle_pair, required=True, metavar="THETA,PHI",
                    help="outgoing direction (toward the camera), degrees")
    ev.set_defaults(func=cmd_table_eval)


# --- raw ----------------------------------------------------------------------------


def cmd_raw_import(args: argparse.Namespace) -> int:
    from .raw import write_raw_npz
    from .raw.csv_io import read_raw_csv
    from .raw.spectral import samples_to_rgb

    samples = read_raw_csv(args.file, radians=args.radians, color_space=args.colorspace, material=args.material)
    if args.to_rgb:
        samples = samples_to_rgb(samples, args.to_rgb)
    write_raw_npz(samples, args.out)
    print(f"wrote {args.out}: {len(samples)} samples, channels {', '.join(samples.channels)} ({samples.color_space})")
    return EXIT_OK


def cmd_raw_export(args: argparse.Namespace) -> int:
    from .raw import read_raw_npz
    from .raw.csv_io import write_raw_csv

    samples = read_raw_npz(args.file)
    write_raw_csv(samples, args.out, radians=args.radians)
    print(f"wrote {args.out}: {len(samples)} samples")
    return EXIT_OK


def cmd_raw_to_rgb(args: argparse.Namespace) -> int:
    from .raw import read_raw_npz, write_raw_npz
    from .raw.spectral import samples_to_rgb

    samples = samples_to_rgb(read_raw_npz(args.file), args.colorspace)
    write_raw_npz(samples, args.out)
    lam = samples.provenance["spectral_source"]["wavelengths_nm"]
    print(f"wrote {args.out}: {len(samples)} samples, {len(lam)} bands {lam[0]:g}-{lam[-1]:g} nm folded to "
          f"R, G, B ({samples.color_space})")
    return EXIT_OK


def cmd_raw_info(args: argparse.Namespace) -> int:
    from .raw import read_raw_npz
    from .raw.summary import format_raw_summary, summarize_raw

    s = summarize_raw(read_raw_npz(args.file))
    print(json.dumps(s, indent=2) if args.json else format_raw_summary(str(args.file), s))
    return EXIT_OK


def cmd_clean(args: argparse.Namespace) -> int:
    from .atomic import write_files_atomic
    from .edit.edits import EditList, apply_edits, edits_bytes, read_edits
    from .outputs import refuse_inputs
    from .raw import Flag, read_raw_npz
    from .raw.samples import raw_npz_bytes

    out = Path(args.out)
    edits_path = out.with_name(out.stem + ".edits.json")
    refuse_inputs([("--out", out), ("the edit list written beside --out", edits_path)], [args.file, args.edits])
    samples = read_raw_npz(args.file)
    manual = read_edits(args.edits) if args.edits else EditList()
    edits = EditList(list(manual.operations))
    if not args.no_auto and not edits.has_auto():
        auto = EditList().add_auto(author=args.author)
        edits = EditList(auto.operations + edits.operations)
    cleaned = apply_edits(samples, edits, source=str(args.edits or "edit list"))
    write_files_atomic({out: raw_npz_bytes(cleaned), edits_path: edits_bytes(edits)})  # both or neither
    e = cleaned.provenance["edits"]
    flagged = int(np.count_nonzero(cleaned.flags & Flag.excluded()))
    print(f"wrote {out}: {len(cleaned)} samples, {e['auto_outliers']} automatic outliers, "
          f"{e['manual_excluded']} excluded by hand, {flagged} not used for resampling; edits in {edits_path}")
    return EXIT_OK


def _add_raw(sub) -> None:
    raw = sub.add_parser("raw", help="import, export and inspect raw measured samples")
    rsub = raw.add_subparsers(dest="raw_command", required=True, metavar="COMMAND")
    imp = rsub.add_parser("import", help="CSV (theta_i, phi_i, theta_o, phi_o, channels...) to RawSamples .npz")
    imp.add_argument("file")
    imp.add_argument("--out", required=True)
    imp.add_argument("--radians", action="store_true", help="angles in the CSV are radians (default degrees)")
    imp.add_argument("--colorspace", help="OCIO colour space of R, G, B columns (default Linear Rec.709 (sRGB))")
    imp.add_argument("--material", help="the material's name (provenance)")
    imp.add_argument("--to-rgb", metavar="COLORSPACE",
                     help="convert spectral columns to RGB in COLORSPACE (CIE 1931 2 deg, the space's white)")
    imp.set_defaults(func=cmd_raw_import)
    exp = rsub.add_parser("export", help="RawSamples .npz to CSV (degrees unless --radians)")
    exp.add_argument("file")
    exp.add_argument("--out", required=True)
    exp.add_argument("--radians", action="store_true")
    exp.set_defaults(func=cmd_raw_export)
    rgb = rsub.add_parser("to-rgb", help="fold spectral samples (400nm, ... channels) to R, G, B (CIE 1931 2 deg, "
                                         "the colour space's white; sigma propagated)")
    rgb.add_argument("file")
    rgb.add_argument("--out", required=True)
    rgb.add_argument("--colorspace", default="Linear Rec.709 (sRGB)",
                     help="target OCIO colour space (default Linear Rec.709 (sRGB))")
    rgb.set_defaults(func=cmd_raw_to_rgb)
    info = rsub.add_parser("info", help="incident directions, planes, coverage holes, value ranges, flags")
    info.add_argument("file")
    info.add_argument("--json", action="store_true")
    info.set_defaults(func=cmd_raw_info)

    clean = sub.add_parser("clean", help="flag outliers (automatic + manual edit list); never deletes samples")
    clean.add_argument("file", help="RawSamples .npz")
    clean.add_argument("--out", required=True, help="cleaned .npz; the edit list used is written beside it")
    clean.add_argument("--edits", help="an edit list JSON (e.g. saved from `usd-brdf view`)")
    clean.add_argument("--no-auto", action="store_true", help="apply only the edit list, no automatic detection")
    clean.add_argument("--author", help="author of the automatic operation (default: the login name)")
    clean.set_defaults(func=cmd_clean)


# --- resample ---------------------------------------------------------------------


def resample_notes(info: dict) -> list[str]:
    """One line each for what ``resample`` decided that a user must know: isotropy, fallbacks."""
    lines = list(info.get("grid_advice", []))
    iso = info.get("isotropy", {})
    if iso.get("isotropic"):
        lines.append(f"isotropic ({iso['reason']}): {iso['mirrored_samples']} mirrored samples complete the scan")
    elif iso.get("half_hemisphere"):
        lines.append("warning: every incident direction covers one half of the outgoing hemisphere and "
                     "--isotropic no was given: the other half is extrapolated")
    fallback = info.get("fallback", [])
    if fallback:
        where = "; ".join(f"{f['where']}: {f['reason']} ({f['fraction']:.0%} of its directions)" for f in fallback)
        lines.append(f"warning: {info['method']} fell back to the scattered baseline at {len(fallback)} of "
                     f"{info['incident_directions']} incident directions: {where}")
    return lines


def cmd_resample(args: argparse.Namespace) -> int:
    import hashlib

    from .raw import read_raw_npz
    from .resample import parse_grid, resample
    from .table.formats import write_table

    samples = read_raw_npz(args.file)
    parameterization, axes = parse_grid(args.grid)
    table = resample(samples, parameterization, axes, method=args.method, radius=args.radius,
                     workers=args.workers, progress=None, where=str(args.file), isotropic=args.isotropic)
    digest = hashlib.sha256(Path(args.file).read_bytes()).hexdigest()
    info = {**table.provenance["resample"], "raw_file": Path(args.file).name, "raw_sha256": digest,
            "grid": str(args.grid)}
    table = _energy(table.replace(provenance={**table.provenance, "resample": info}), args.energy, str(args.out))
    write_table(table, args.out)
    print(f"wrote {args.out}: {' x '.join(str(n) for n in table.shape)} {parameterization} table, "
          f"{info['cells_measured_fraction']:.1%} of cells measured, "
          f"residual vs samples median {info['residual_vs_samples']['median']:.2%}")
    for line in resample_notes(info):
        print(line)
    return EXIT_OK


def _add_resample(sub) -> None:
    r = sub.add_parser("resample", help="resample cleaned raw samples onto a regular table grid")
    r.add_argument("file", help="RawSamples .npz (cleaned: flagged samples are left out)")
    r.add_argument("--grid", required=True,
                   help="degrees start:stop:step per axis, e.g. theta_i=0:80:5,phi_i=0:360:10,theta_o=0:89:1,"
                        "phi_o=0:360:2 (or theta_i,theta_o,delta_phi for an isotropic table), or a TOML file")
    r.add_argument("--out", required=True, help="table file (.exr; .binary or .mbsdf are resampled again)")
    r.add_argument("--method", choices=("nurbs", "scattered"), default="nurbs",
                   help="NURBS curves and lofted surfaces (default) or the scattered-data RBF baseline")
    r.add_argument("--radius", choices=("log", "linear"), default="log",
                   help="radial coordinate of the lobe surface: log(1 + f/f_s) (default) or f itself")
    r.add_argument("--isotropic", choices=("auto", "yes", "no"), default="auto",
                   help="complete the scan by its mirror image about each plane of incidence: yes, no, or auto "
                        "(default: when the grid is isotropic or every incident direction was measured over one "
                        "half of the outgoing hemisphere)")
    _energy_option(r)
    r.add_argument("--workers", type=int, default=None, help="threads (default: all cores)")
    r.set_defaults(func=cmd_resample)


# --- publish ----------------------------------------------------------------------


def cmd_publish(args: argparse.Namespace) -> int:
    from .usd.publish import publish

    r = publish(args.table, args.name, args.out, version=args.version, usdz=args.usdz, force=args.force)
    if r.energy.gains:
        print(r.energy.warning(str(args.table)).replace("`--energy clamp`", "`usd-brdf table convert --energy clamp`"),
              file=sys.stderr)
    print(f"wrote {r.root_layer} (version v{r.version:03d}: {r.version_layer}"
          + (f", {r.usdz}" if r.usdz else "") + f"); preview fit error {r.preview_fit_error:.1%}")
    return EXIT_OK


def _add_publish(sub) -> None:
    p = sub.add_parser("publish", help="publish a table as a versioned USD material asset")
    p.add_argument("table", help="the table file (.exr, .binary, .mbsdf)")
    p.add_argument("--name", required=True, help="the asset (and Material prim) name, a USD identifier")
    p.add_argument("--out", required=True, help="the folder the asset folder NAME/ is created in")
    p.add_argument("--version", type=int, help="version number (default: the next one)")
    p.add_argument("--usdz", action="store_true", help="also package the version as NAME.usdz")
    p.add_argument("--force", action="store_true", help="replace an existing version")
    p.set_defaults(func=cmd_publish)


# --- bind -------------------------------------------------------------------------


def cmd_bind(args: argparse.Namespace) -> int:
    from .usd.bind import bind

    out = bind(args.shot, args.material, args.prim, args.out, strength=args.strength, purpose=args.purpose)
    print(f"wrote {out}: {Path(args.material).stem} bound to {len(args.prim)} prim(s); open {out} for the shot "
          "with the binding")
    return EXIT_OK


def _add_bind(sub) -> None:
    from .usd.bind import PURPOSES, STRENGTHS

    b = sub.add_parser("bind", help="bind a published material to shot prims in a new override layer")
    b.add_argument("--shot", required=True, help="the shot's root layer (never modified)")
    b.add_argument("--material", required=True, help="the material asset's root layer (from publish)")
    b.add_argument("--prim", required=True, action="append", help="a prim path to bind (repeatable)")
    b.add_argument("--out", required=True, help="the override layer to write (.usda)")
    b.add_argument("--strength", choices=STRENGTHS, default="weakerThanDescendants")
    b.add_argument("--purpose", choices=PURPOSES, default=None,
                   help="bind for this purpose only: full (final renders) or preview (default: all purposes)")
    b.set_defaults(func=cmd_bind)


# --- validate ---------------------------------------------------------------------


def cmd_validate(args: argparse.Namespace) -> int:
    from .usd.validate import validate

    findings = validate(args.file)
    for f in findings:
        print(f.line())
    errors = sum(f.severity == "error" for f in findings)
    warnings_ = len(findings) - errors
    print(f"{args.file}: {errors} error(s), {warnings_} warning(s)", file=sys.stderr)
    return 2 if errors else (1 if warnings_ else EXIT_OK)


def _add_validate(sub) -> None:
    v = sub.add_parser("validate", help="UsdValidation plus the measured-material rules; exit 0 ok, 1 warnings, "
                                        "2 errors")
    v.add_argument("file", help="a USD layer: a material asset, a shot, an override")
    v.set_defaults(func=cmd_validate)


# --- env --------------------------------------------------------------------------


def cmd_env(args: argparse.Namespace) -> int:
    from .usd import environment, shell_exports

    print(json.dumps(environment(), indent=2) if args.json else shell_exports())
    return EXIT_OK


def _add_env(sub) -> None:
    e = sub.add_parser("env", help="environment variables that let usdview and other USD tools see the "
                                   "usdBrdf schema and shader: eval \"$(usd-brdf env)\"")
    e.add_argument("--json", action="store_true", help="print the variables as JSON instead of export lines")
    e.set_defaults(func=cmd_env)


# --- plot -------------------------------------------------------------------------


def _load_source(path: str):
    """RawSamples for .npz, a BrdfTable for table formats."""
    if str(path).lower().endswith(".npz"):
        from .raw import read_raw_npz

        return read_raw_npz(path)
    from .table.formats import read_table

    return read_table(path)


def cmd_plot(args: argparse.Namespace) -> int:
    from .viz.plots import plot

    source = _load_source(args.file)
    table = _load_source(args.table) if args.table else None
    plot(args.kind, source, args.out, incident=args.incident, log=not args.linear, channel=args.channel,
         table=table)
    print(f"wrote {args.out}")
    return EXIT_OK


def cmd_view(args: argparse.Namespace) -> int:
    from .viz.view import write_view

    write_view(_load_source(args.file), args.out, name=Path(args.file).stem)
    print(f"wrote {args.out}")
    return EXIT_OK


def _add_plot(sub) -> None:
    from .viz import PLOT_KINDS as KINDS

    p = sub.add_parser("plot", help="PNG figures of raw samples or tables")
    p.add_argument("file", help="raw samples (.npz) or a table (.exr, .binary, .mbsdf)")
    p.add_argument("--kind", required=True, choices=KINDS)
    p.add_argument("--incident", type=_angle_pair, default=(0.0, 0.0), metavar="THETA,PHI",
                   help="incident direction, degrees (default 0,0); raw data uses the nearest measured one")
    p.add_argument("--out", required=True, metavar="FIG.png")
    p.add_argument("--table", help="a table to draw under raw samples (--kind compare/runs)")
    p.add_argument("--channel", help="one channel (default: the mean of all)")
    p.add_argument("--linear", action="store_true", help="linear value axis (default: log)")
    p.set_defaults(func=cmd_plot)

    v = sub.add_parser("view", help="a self-contained interactive HTML view (and outlier editor for raw data)")
    v.add_argument("file", help="raw samples (.npz) or a table (.exr, .binary, .mbsdf)")
    v.add_argument("--out", required=True, metavar="VIEW.html")
    v.set_defaults(func=cmd_view)


# --- device and acquire --------------------------------------------------------------


def _host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def cmd_device_simulate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from .device.simulator import Defects, Link, SimulatedDevice, announce_line, serve_pty, serve_tcp
    from .models import get_model

    if args.preset:
        from .device.presets import load_preset

        preset = load_preset(args.preset)
        material, seed, defects = preset.material, preset.seed, preset.defects
    else:
        material, seed = args.material, 0
        defects = Defects()
    get_model(material)  # an unknown material fails before anything is served
    seed = args.seed if args.seed is not None else seed
    if args.noise is not None or args.outlier_rate is not None or args.jitter_deg is not None:
        defects = replace(defects, **{k: v for k, v in (("noise", args.noise), ("outlier_rate", args.outlier_rate),
                                                        ("jitter_deg", args.jitter_deg))
                                      if v is not None})
    truth = open(args.truth, "a", encoding="utf-8") if args.truth else None
    device = SimulatedDevice(material, seed, defects, truth, wavelengths_nm=args.spectral)
    link = Link(device, args.fault_rate, seed, args.stall, args.hangup_after, args.reset_after)
    try:
        if args.listen:
            serve_tcp(link, *args.listen, announce=announce_line)
        else:
            serve_pty(link, announce=announce_line)
    except KeyboardInterrupt:
        return EXIT_OK
    return EXIT_OK


def cmd_acquire(args: argparse.Namespace) -> int:
    from .device.acquire import acquire
    from .device.driver import DeviceError, DeviceTimeout, Reflectometer, SettingError
    from .device.journal import JournalWriteError
    from .device.plan import load_plan

    plan = load_plan(args.plan)
    if args.log:
        handler = logging.FileHandler(args.log)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        device_log = logging.getLogger("usd_brdf.device")
        device_log.addHandler(handler)
        device_log.setLevel(logging.DEBUG)
    try:
        device = Reflectometer(args.device, timeout=args.timeout)
    except DeviceTimeout as e:
        print(f"usd-brdf: error: {e}", file=sys.stderr)
        return EXIT_INTERRUPTED
    try:
        result = acquire(device, plan, args.out, resume=args.resume, sample=args.sample,
                         operator=args.operator, progress=_progress_bar)
    except DeviceTimeout as e:
        print(f"usd-brdf: interrupted: {e}; run again with --resume to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print("usd-brdf: interrupted by the user; run again with --resume to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    except JournalWriteError as e:
        print(f"usd-brdf: error: {e}", file=sys.stderr)
        return EXIT_STORAGE
    except SettingError as e:
        print(f"usd-brdf: error: {args.plan}: [device] {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except DeviceError as e:
        print(f"usd-brdf: device error: {e}", file=sys.stderr)
        return EXIT_DEVICE
    finally:
        device.close()
    if result.torn_bytes:
        print(f"repaired the journal's torn tail ({result.torn_bytes} bytes)")
    print(f"wrote {result.raw_path}: {result.samples} samples, {len(result.missing)} plan point(s) missing "
          f"({', '.join(sorted({why.split(':')[0] for _, why in result.missing})) or 'none'}); "
          f"{result.stats['retries']} retries, {result.stats['rehomed']} re-homes")
    return EXIT_OK


def _progress_bar(total: int, done: int):
    from tqdm import tqdm

    bar = tqdm(total=total, initial=done, unit="sample", desc="acquire", dynamic_ncols=True, file=sys.stderr)
    return bar.update


MAX_BANDS = 40


def _bands(text: str) -> tuple[float, ...]:
    """``START:STOP:STEP`` in nm (STOP included) -> the band centres."""
    try:
        start, stop, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:STOP:STEP in nm, got {text!r}") from None
    n = (stop - start) / step if step > 0 else -1
    if not (360 <= start < stop <= 830 and 1 <= n < MAX_BANDS):
        raise argparse.ArgumentTypeError(f"bands {text!r}: need 360 <= START < STOP <= 830 nm, STEP > 0 and "
                                         f"at most {MAX_BANDS} bands (a reply line holds 4096 bytes)")
    return tuple(float(start + k * step) for k in range(int(n + 1e-9) + 1))


def _add_device(sub) -> None:
    dev = sub.add_parser("device", help="the reflectometer simulator")
    dsub = dev.add_subparsers(dest="device_command", required=True, metavar="COMMAND")
    sim = dsub.add_parser("simulate", help="serve the device protocol for a ground-truth material")
    which = sim.add_mutually_exclusive_group(required=True)
    which.add_argument("--material", help="a model name from usd_brdf.models (e.g. silk_lining)")
    which.add_argument("--preset", metavar="FILE", help="a material preset: model and device defects "
                                                        "(assets/materials/*.toml)")
    where = sim.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal (default)")
    where.add_argument("--listen", type=_host_port, metavar="127.0.0.1:PORT", help="serve on a loopback TCP port")
    sim.add_argument("--noise", type=float, help="relative measurement noise (default: the preset's, else 0.01)")
    sim.add_argument("--outlier-rate", type=float, help="outliers per reading (default: the preset's, else 0.002)")
    sim.add_argument("--jitter-deg", type=float,
                     help="positioning jitter of both arms, deg (default: the preset's, else 0.03)")
    sim.add_argument("--spectral", nargs="?", const="400:700:20", type=_bands, metavar="START:STOP:STEP",
                     help="a spectral instrument: bands in nm (default 400:700:20, 16 bands); the RGB model "
                          "is upsampled by Smits (1999)")
    sim.add_argument("--fault-rate", type=float, default=0.0, help="link faults per reply")
    sim.add_argument("--stall", type=float, default=1.5, help="seconds a stalled reply is late (default 1.5)")
    sim.add_argument("--hangup-after", type=int, default=None, metavar="N", help="drop the link once after N replies")
    sim.add_argument("--reset-after", type=int, default=None, metavar="N", help="reset the device once after N replies")
    sim.add_argument("--seed", type=int, help="defects' random seed (default: the preset's, else 0)")
    sim.add_argument("--truth", metavar="FILE", help="append every measurement's ground truth (JSON lines)")
    sim.set_defaults(func=cmd_device_simulate)

    acq = sub.add_parser("acquire", help="run a scan plan on a reflectometer into a journal and raw.npz")
    acq.add_argument("--device", required=True, metavar="URL", help="pyserial URL: /dev/tty..., socket://HOST:PORT")
    acq.add_argument("--plan", required=True, help="TOML scan plan (assets/plans/)")
    acq.add_argument("--out", required=True, metavar="DIR")
    acq.add_argument("--resume", action="store_true", help="continue the interrupted scan in DIR")
    acq.add_argument("--sample", help="the material sample's name (provenance)")
    acq.add_argument("--operator", help="who ran the scan (provenance; default: the login name)")
    acq.add_argument("--timeout", type=float, default=0.5, help="seconds to wait for each reply (default 0.5)")
    acq.add_argument("--log", metavar="FILE", help="write every line sent to and read from the device to FILE")
    acq.set_defaults(func=cmd_acquire)


# --- demo --------------------------------------------------------------------------

EXIT_POINT_NOT_SHOWN = 2


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    start = time.perf_counter()
    summary = run_demo(args.out_dir, quick=args.quick, assets=args.assets)
    point = summary["point"]
    m, p, r = point["measured"], point["plastic"], point["ratios"]
    print(f"measured: {m['verdict']} (FLIP {m['flip_mean']:.4f}, dE00 {m['de2000_mean']:.3f}); "
          f"UsdPreviewSurface: {p['verdict']} (FLIP {p['flip_mean']:.4f}, dE00 {p['de2000_mean']:.3f}); "
          f"fallback/measured: FLIP {r['flip_mean']:.2f}x, dE00 {r['de2000_mean']:.2f}x")
    verdict = "the measured material passes and beats the fallback" if point["holds"] else \
        "NOT SHOWN: the measured material does not pass with 2x lower FLIP and CIEDE2000"
    print(f"{verdict}; {time.perf_counter() - start:.0f} s; open {Path(args.out_dir) / 'index.html'}")
    return EXIT_OK if point["holds"] else EXIT_POINT_NOT_SHOWN


def _add_demo(sub) -> None:
    d = sub.add_parser("demo", help="the whole pipeline end to end on the shipped defaults: measure, clean, "
                                    "resample, publish, bind, light, render, approve (exit 0 when the measured "
                                    "material passes and beats its fallback 2x, 2 when not, 3 bad input)")
    d.add_argument("out_dir", metavar="OUT_DIR", help="the result folder (replaced whole); open its index.html")
    d.add_argument("--quick", action="store_true", help="a smaller scan and frame (<= 3 minutes on 2 cores)")
    d.add_argument("--assets", help="the shipped assets folder (default: ./assets, else the source tree's)")
    d.set_defaults(func=cmd_demo)


# --- main --------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usd-brdf",
        description="Measured BRDFs: from reflectometer data to colour-managed USD material assets.",
    )
    parser.add_argument("--version", action="version", version=f"usd-brdf {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_table(sub)
    _add_raw(sub)
    _add_resample(sub)
    _add_publish(sub)
    _add_bind(sub)
    _add_validate(sub)
    _add_env(sub)
    _add_plot(sub)
    _add_device(sub)
    _add_render(sub)
    _add_compare(sub)
    _add_approve(sub)
    _add_probe(sub)
    _add_plate(sub)
    _add_demo(sub)
    return parser


# --- render -----------------------------------------------------------------------


def cmd_render(args: argparse.Namespace) -> int:
    from .models import get_model
    from .render.film import write_display_png, write_exr
    from .render.render import metadata, render_file
    from .render.tracer import RenderSettings

    width, height = args.res
    if width < 1 or height < 1 or width * height > 16384 * 16384:
        raise UsdBrdfError(f"--res: expected 1..16384 pixels each way, found {width} {height}")
    if args.spp < 1:
        raise UsdBrdfError(f"--spp: expected >= 1, found {args.spp}")
    aovs = [a for a in (args.aov or "").split(",") if a]
    unknown = sorted(set(aovs) - {"albedo", "normal", "depth"})
    if unknown:
        raise UsdBrdfError(f"--aov: unknown {', '.join(unknown)}; known: albedo, normal, depth")
    overrides = {}
    for item in args.model or []:
        prim, _, name = item.partition("=")
        if not prim or not name:
            raise UsdBrdfError(f"--model: expected MATERIAL_PATH=MODEL, found {item!r}")
        overrides[prim] = get_model(name)
    threads = args.threads or os.cpu_count() or 1
    settings = RenderSettings(width, height, args.spp, args.seed, args.max_depth, threads)
    progress = _render_bar if sys.stderr.isatty() else None
    result = render_file(args.scene, settings, camera=args.camera, overrides=overrides, aovs=aovs, ocio=args.ocio,
                         progress_factory=progress, scheduler=args.scheduler, workers=args.workers,
                         render_context=args.render_context)
    write_exr(args.out, result.image, metadata(result, args.scene, args.ocio), result.aovs)
    shown = ""
    if args.display:
        display, view = write_display_png(args.display, result.image, result.working_space, args.display_name,
                                          args.view, args.ocio)
        shown = f", {args.display} ({display} / {view})"
    rate = result.paths / max(result.seconds, 1e-9)
    print(f"wrote {args.out}{shown}: {width}x{height}, {args.spp} spp, seed {args.seed}, {result.working_space}; "
          f"{result.seconds:.1f} s ({rate / 1e6:.2f} M samples/s)")
    return EXIT_OK


def _render_bar(total: int):
    from tqdm import tqdm

    return tqdm(total=total, unit="path", unit_scale=True, desc="render", dynamic_ncols=True, file=sys.stderr)


def _add_render(sub) -> None:
    r = sub.add_parser("render", help="path-trace a USD stage to a linear EXR (OCIO scene_linear)")
    r.add_argument("scene", help="the USD stage (payloads are loaded)")
    r.add_argument("--out", required=True, help="the EXR to write (linear, working space, with metadata)")
    r.add_argument("--camera", help="the UsdGeom.Camera prim path (default: the first found)")
    r.add_argument("--res", nargs=2, type=int, default=(512, 512), metavar=("W", "H"))
    r.add_argument("--spp", type=int, default=64, help="samples per pixel (default 64)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--max-depth", type=int, default=8, help="maximum path length in bounces (default 8)")
    r.add_argument("--display", help="also write this PNG through the OCIO display/view")
    r.add_argument("--display-name", help="OCIO display for --display (default: the config's)")
    r.add_argument("--view", help="OCIO view for --display (default: the display's)")
    r.add_argument("--aov", help="comma-separated AOV layers in the EXR: albedo, normal, depth")
    r.add_argument("--model", action="append", metavar="MATERIAL=MODEL",
                   help="render a Material with an analytic model from usd_brdf.models (repeatable)")
    r.add_argument("--render-context", choices=("usdBrdf", "universal"), default="usdBrdf",
                   help="usdBrdf: measured shaders first (default); universal: every Material by its "
                        "UsdPreviewSurface fallback, as a renderer without usd_brdf sees it")
    r.add_argument("--ocio", help="OCIO config URI or path (default: $OCIO, else the pinned built-in)")
    r.add_argument("--threads", type=int, help="threads on this machine (default: all cores)")
    where = r.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="render on a local Dask cluster of N worker processes")
    where.add_argument("--scheduler", help="render on an existing Dask scheduler (tcp://host:port)")
    r.set_defaults(func=cmd_render)


# --- compare ----------------------------------------------------------------------


def cmd_compare(args: argparse.Namespace) -> int:
    from .compare.compare import EXIT_FOR, compare

    report = compare(args.cg, args.photo, args.out, cg_colorspace=args.cg_colorspace,
                     photo_colorspace=args.photo_colorspace, mask=args.mask, rois=args.roi or [],
                     exposure_match=args.exposure_match, display=args.display, view=args.view,
                     thresholds=args.thresholds, ocio=args.ocio, spatial=args.de2000 == "scielab")
    for name, region in report["regions"].items():
        m = region["metrics"]
        print(f"{name}: {region['verdict']}: FLIP mean {m['flip_mean']:.4f} p95 {m['flip_p95']:.4f}, "
              f"dE00 mean {m['de2000_mean']:.3f} p95 {m['de2000_p95']:.3f}, luminance {m['luminance']:+.2%}"
              + (f" ({'; '.join(region['reasons'])})" if region["reasons"] else ""))
    print(f"{report['verdict'].upper()}: wrote {Path(args.out) / 'report.html'}")
    return EXIT_FOR[report["verdict"]]


def _add_compare(sub) -> None:
    c = sub.add_parser("compare", help="compare a CG render with a photograph: metrics, verdict, report "
                                       "(exit 0 pass, 1 warn, 2 fail, 3 bad input)")
    c.add_argument("--cg", required=True, help="the render (linear EXR)")
    c.add_argument("--photo", required=True, help="the photograph (8/16-bit sRGB JPEG/PNG/TIFF, or linear EXR)")
    c.add_argument("--cg-colorspace", help="OCIO colour space of the render (default: its metadata, else "
                                           "linear Rec.709)")
    c.add_argument("--photo-colorspace", help="OCIO colour space of the photo (default: sRGB-encoded for "
                                              "8/16-bit files, else its metadata)")
    c.add_argument("--mask", help="PNG: pixels > 0.5 take part in every region")
    c.add_argument("--roi", action="append", metavar="NAME=x,y,w,h", help="a named region in pixels (repeatable)")
    c.add_argument("--exposure-match", default="none", metavar="REGION|none",
                   help="scale the render so its mean luminance in REGION (frame or a --roi) matches the photo's")
    c.add_argument("--display", help="OCIO display (default: the config's)")
    c.add_argument("--view", help="OCIO view (default: the display's)")
    c.add_argument("--de2000", choices=("scielab", "pixel"), default="scielab",
                   help="CIEDE2000 on S-CIELAB filtered images at 67 ppd (default: unresolvable pixel noise does "
                        "not count) or per pixel")
    c.add_argument("--thresholds", help="TOML thresholds (default: the built-in ones, docs/approvals.md)")
    c.add_argument("--ocio", help="OCIO config URI or path (default: $OCIO, else the pinned built-in)")
    c.add_argument("--out", required=True, help="the report folder (report.json, report.html, PNGs)")
    c.set_defaults(func=cmd_compare)


def cmd_approve(args: argparse.Namespace) -> int:
    from .compare.approve import EXIT_FOR, approve

    summary = approve(args.manifest, args.out, scheduler=args.scheduler, workers=args.workers)
    for row in summary["entries"]:
        print(f"{row['name']}: {row['verdict']} ({row['status']})" + (f": {row['error']}" if "error" in row else ""))
    print(f"{summary['verdict'].upper()}: wrote {Path(args.out) / 'index.html'}")
    return EXIT_FOR.get(summary["verdict"], EXIT_BAD_INPUT)


def _add_approve(sub) -> None:
    a = sub.add_parser("approve", help="render and compare every entry of a manifest on Dask "
                                       "(exit 0 all pass, 1 a warning, 2 a failure, 3 bad input or an entry error)")
    a.add_argument("manifest", help="TOML manifest: [defaults] and [[entry]] tables (docs/approvals.md)")
    a.add_argument("--out", required=True, help="the folder for every entry's render and report, and index.html")
    where = a.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="an existing Dask scheduler (default: a LocalCluster)")
    where.add_argument("--workers", type=int, help="LocalCluster worker processes (default: all cores)")
    a.set_defaults(func=cmd_approve)


# --- probe ------------------------------------------------------------------------


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n:
        raise UsdBrdfError(f"{what}: expected {n} comma-separated numbers, found {text!r}")
    return values


def cmd_probe_merge(args: argparse.Namespace) -> int:
    import OpenImageIO as oiio

    from .imageio import write_image
    from .lighting.hdr import merge, read_bracket

    bracket = read_bracket(args.bracket, args.times)
    merged = merge(bracket)
    write_image(args.out, merged.radiance, oiio.FLOAT, ("R", "G", "B"), {
        "compression": "zip", "usdBrdf:colorSpace": args.colorspace, "oiio:ColorSpace": args.colorspace,
        "usdBrdf:bracket": {"files": [Path(f).name for f in bracket.paths], "times_s": bracket.times.tolist(),
                            "bits": bracket.bits, "clipped_fraction": merged.clipped,
                            "response": None if merged.response is None else merged.response.tolist()}})
    if args.figures:
        from .viz.lighting import exposures_figure, response_figure

        Path(args.figures).mkdir(parents=True, exist_ok=True)
        if merged.response is not None:
            response_figure(merged.response, Path(args.figures) / "response.png")
        exposures_figure(merged.radiance, Path(args.figures) / "exposures.png", args.colorspace)
    stops = float(np.log2(bracket.times.max() / bracket.times.min()))
    print(f"wrote {args.out}: {len(bracket.images)} exposures over {stops:.1f} stops, "
          f"{'response recovered (Debevec-Malik)' if bracket.encoded else 'linear inputs'}; "
          f"{merged.clipped:.3%} of pixels clipped in every exposure")
    return EXIT_OK


def cmd_probe_unwrap(args: argparse.Namespace) -> int:
    import OpenImageIO as oiio

    from .imageio import read_rgb
    from .lighting import LightingError
    from .lighting.mirrorball import Ball, detect_ball, fill, merge, unwrap

    found = []

    def ball(image, path, center, radius, view):
        if (center is None) != (radius is None):
            raise LightingError(f"{path}: give both --center X,Y and --radius R, or neither (to detect the ball)")
        if center is None:
            centre, r = detect_ball(image)
            found.append(f"{Path(path).name}: ball at {centre[0]:.1f},{centre[1]:.1f} radius {r:.1f} (detected)")
            return Ball(centre, r, _floats(view, 3, "--view-dir"))
        return Ball(_floats(center, 2, "--center"), float(radius), _floats(view, 3, "--view-dir"))

    photo, _ = read_rgb(args.ball, "mirror-ball image", LightingError)
    parts = [unwrap(photo, ball(photo, args.ball, args.center, args.radius, args.view_dir), args.width,
                    reflectance=args.reflectance)]
    if args.second:
        second, _ = read_rgb(args.second, "second mirror-ball image", LightingError)
        parts.append(unwrap(second, ball(second, args.second, args.second_center, args.second_radius,
                                         args.second_view_dir), args.width, reflectance=args.reflectance))
    for line in found:
        print(line)
    result = merge(parts) if len(parts) > 1 else parts[0]
    probe = fill(result)
    from .imageio import write_image

    write_image(args.out, probe, oiio.FLOAT, ("R", "G", "B"), {
        "compression": "zip", "usdBrdf:colorSpace": args.colorspace, "oiio:ColorSpace": args.colorspace,
        "usdBrdf:probe": {"convention": "UsdLux DomeLight lat-long (+Y up, -Z at u = 0, +X at u = 1/4)",
                          "balls": [str(args.ball)] + ([str(args.second)] if args.second else []),
                          "filled_fraction": float(1.0 - result.valid.mean()),
                          "reflectance": args.reflectance}})
    if args.mask_out:
        write_image(args.mask_out, result.valid.astype(np.uint8) * 255, oiio.UINT8)
    if args.figure:
        from .viz.lighting import probe_figure

        probe_figure(probe, result.valid, args.figure, args.colorspace)
    print(f"wrote {args.out}: {args.width}x{args.width // 2} lat-long, {1.0 - result.valid.mean():.1%} "
          f"filled (blind spot and rim)")
    return EXIT_OK


def _add_probe(sub) -> None:
    from .color.names import LINEAR_REC709

    p = sub.add_parser("probe", help="HDR light probes from bracketed mirror-ball photographs")
    ps = p.add_subparsers(dest="probe_cmd", required=True)
    m = ps.add_parser("merge", help="merge a bracket (8/16-bit sRGB-encoded or linear EXR) into a linear HDR")
    m.add_argument("bracket", nargs="+", help="the exposures")
    m.add_argument("--times", help="exposure times: 'file seconds' or 'seconds' per line (default: EXIF)")
    m.add_argument("--out", required=True, help="the HDR EXR")
    m.add_argument("--colorspace", default=LINEAR_REC709, help="OCIO colour space of the result's primaries")
    m.add_argument("--figures", help="also write response.png and exposures.png into this folder")
    m.set_defaults(func=cmd_probe_merge)
    u = ps.add_parser("unwrap", help="unwrap a mirror-ball HDR into a UsdLux lat-long probe")
    u.add_argument("ball", help="the mirror-ball HDR image (linear)")
    u.add_argument("--out", required=True, help="the lat-long EXR (DomeLight orientation)")
    u.add_argument("--center", help="X,Y of the ball's centre in pixels (default: detected)")
    u.add_argument("--radius", type=float, help="the ball's radius in pixels (default: detected)")
    u.add_argument("--view-dir", default="0,0,-1", help="world direction the camera looked along (default 0,0,-1)")
    u.add_argument("--second", help="a second ball image, shot from another direction, to fill the blind spot")
    u.add_argument("--second-center")
    u.add_argument("--second-radius", type=float)
    u.add_argument("--second-view-dir", default="1,0,0")
    u.add_argument("--width", type=int, default=1024, help="lat-long width (height is half)")
    u.add_argument("--reflectance", type=float, default=1.0, help="the ball's reflectance (chrome: ~0.6-0.8)")
    u.add_argument("--colorspace", default=LINEAR_REC709, help="OCIO colour space of the probe")
    u.add_argument("--mask-out", help="also write the mask of directions seen (PNG, white = seen)")
    u.add_argument("--figure", help="also write a PNG of the probe with the filled directions outlined")
    u.set_defaults(func=cmd_probe_unwrap)


def cmd_plate_calibrate(args: argparse.Namespace) -> int:
    import OpenImageIO as oiio

    from .color.ocio import working_space
    from .compare.images import load_image
    from .imageio import write_image
    from .lighting.plate import apply, calibrate_chart, calibrate_grey

    working = working_space(args.ocio)
    plate = load_image(args.plate, "plate", args.plate_colorspace, args.ocio)
    pixels = plate.pixels
    if args.grey:
        calibration = calibrate_grey(pixels, _floats(args.grey, 4, "--grey"))
    else:
        encoded = plate.bit_depth in ("uint8", "uint16")
        calibration = calibrate_chart(pixels, _floats(args.chart, 4, "--chart"), working, args.ocio,
                                      clip_level=float(pixels.max()) if encoded else None, chart_name=args.chart_name)
    write_image(args.out, apply(pixels, calibration), oiio.FLOAT, ("R", "G", "B"), {
        "compression": "zip", "usdBrdf:colorSpace": working, "oiio:ColorSpace": working,
        "usdBrdf:plateCalibration": {"method": calibration.method, "matrix": calibration.matrix.tolist(),
                                     "residual_de2000": calibration.residual_de2000, "source": str(args.plate),
                                     "source_sha256": plate.sha256, "source_colorspace": plate.source_space}})
    detail = (f"{calibration.patches_used} patches, mean CIEDE2000 {calibration.residual_de2000:.2f}"
              if calibration.method == "chart" else "grey card at 18%")
    print(f"wrote {args.out}: {working}, {detail}")
    return EXIT_OK


def _add_plate(sub) -> None:
    from .lighting.plate import CHART

    p = sub.add_parser("plate", help="bring a photograph (plate) to scene-linear colour")
    ps = p.add_subparsers(dest="plate_cmd", required=True)
    c = ps.add_parser("calibrate", help="exposure and white balance from a grey card, or a 3x3 matrix from a "
                                        "ColorChecker, into the working space")
    c.add_argument("plate", help="the photograph (8/16-bit sRGB-encoded, or linear EXR)")
    which = c.add_mutually_exclusive_group(required=True)
    which.add_argument("--grey", metavar="X,Y,W,H", help="the grey card's rectangle (pixels)")
    which.add_argument("--chart", metavar="X,Y,W,H", help="the ColorChecker's 4x6 patch area, dark skin top left")
    c.add_argument("--chart-name", default=CHART, help=f"colour-science reference chart (default {CHART!r})")
    c.add_argument("--plate-colorspace", help="OCIO colour space of the plate (default: sRGB-encoded for "
                                              "8/16-bit files, else its metadata)")
    c.add_argument("--ocio", help="OCIO config URI or path")
    c.add_argument("--out", required=True, help="the calibrated plate (linear EXR, working space)")
    c.set_defaults(func=cmd_plate_calibrate)


def _one_line_warnings(message, category, filename, lineno, file=None, line=None):
    print(f"usd-brdf: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("default")  # a user sees every data warning, once
        warnings.showwarning = _one_line_warnings
        return _run(args)


#: The options (argparse dests) that name files or folders a command writes.
OUTPUT_DESTS = ("out", "output", "out_dir", "display", "figure", "figures", "mask_out", "log")


def _refuse_overwriting_inputs(args: argparse.Namespace) -> None:
    """No output of a command may be one of its input files (:func:`usd_brdf.outputs.refuse_inputs`)."""
    from .outputs import refuse_inputs

    values = vars(args)
    outputs = [(f"--{d.replace('_', '-')}", values[d]) for d in OUTPUT_DESTS if isinstance(values.get(d), str)]
    inputs = [v for d, value in values.items() if d not in OUTPUT_DESTS
              for v in (value if isinstance(value, list) else [value]) if isinstance(v, str)]
    refuse_inputs(outputs, inputs)


def _run(args: argparse.Namespace) -> int:
    try:
        _refuse_overwriting_inputs(args)
        return args.func(args)
    except BrokenPipeError:  # output piped into `head` and closed: not an error
        sys.stdout = None
        return EXIT_OK
    except (UsdBrdfError, OSError) as e:
        if args.debug:
            raise
        print(f"usd-brdf: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
