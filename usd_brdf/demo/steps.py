"""The demo's stages as functions of one :class:`Context`, in :data:`STAGES` order.

Frames and units are the project's (docs/conventions): BRDFs in 1/sr without the
cosine, renders as scene-linear radiance in the OCIO working space (ACEScg), probes
as UsdLux lat-long radiance (+Y up).
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .runner import CLOTH_PRIM, MATERIAL, MATERIAL_PRIM, PRESET, DemoError, DemoSettings, Runner

# The photographer shoots the ball looking along -Z (from the shot camera's side) and
# along +X; each view's blind spot (straight behind the ball) is seen by the other.
BALL_VIEWS = ((0.0, 0.0, -1.0), (1.0, 0.0, 0.0))
MATTE_EROSION_PX = 2                # the approval region stays this far inside the cloth's silhouette


@dataclass
class Context:
    work: Path
    assets: Path
    settings: DemoSettings
    run: Runner
    artefacts: dict = field(default_factory=dict)
    values: dict = field(default_factory=dict)
    cleanup: contextlib.ExitStack = field(default_factory=contextlib.ExitStack)

    def path(self, *parts: str) -> Path:
        """A file in the demo folder (its folder created)."""
        p = self.work.joinpath(*parts)
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def folder(self, *parts: str) -> Path:
        """A folder in the demo folder (created)."""
        p = self.work.joinpath(*parts)
        p.mkdir(parents=True, exist_ok=True)
        return p

    def keep(self, group: str, label: str, path: Path) -> None:
        self.artefacts.setdefault(group, []).append({"label": label, "path": self.run.rel(path)})


# --- measurement ---------------------------------------------------------------------


SAMPLE, OPERATOR = "silk lining (costume sample)", "usd-brdf demo"   # the scan's provenance
#: The scan's reply and per-sample timeouts (s). The scan thread shares its process with the
#: renders of the probe and photograph stages: a cold numba compilation holds the GIL for a
#: minute or more, during which the thread cannot read the simulator's (waiting) replies, so
#: the instrument defaults (0.5 s, 5 s) would fail a healthy scan on a fresh install.
REPLY_TIMEOUT_S, SAMPLE_TIMEOUT_S = 5.0, 600.0


def acquire_start(ctx: Context) -> None:
    """Start the simulator (a separate process, as an instrument is) and the scan; the scan
    runs in a background thread while the set is photographed, as on a shoot."""
    from ..device.plan import load_plan
    from ..device.start import simulator_process

    preset = ctx.assets / "materials" / f"{PRESET}.toml"
    plan = ctx.assets / "plans" / f"{ctx.settings.plan}.toml"
    scan = ctx.folder("scan")
    with ctx.run.stage("acquire: start the scan") as st:
        url, pid = ctx.cleanup.enter_context(simulator_process(preset, scan / "simulator.log"))
        scan_thread = _Scan(url, load_plan(plan), scan)
        scan_thread.start()
        ctx.values["scan"] = (scan_thread, time.perf_counter())
        st.command = f"usd-brdf device simulate --preset {ctx.run.show_path(preset)} --listen 127.0.0.1:0 &"
        ctx.run.command(st, "acquire", "--device", url, "--plan", plan, "--out", scan, "--sample", SAMPLE,
                        "--operator", OPERATOR, "--timeout", f"{REPLY_TIMEOUT_S:g}",
                        "--sample-timeout", f"{SAMPLE_TIMEOUT_S:g}")
        st.command += " &"
        st.summary = (f"simulator pid {pid} at {url}; scanning {len(scan_thread.plan):,} plan points ({plan.name}) "
                      f"in the background")
        st.outputs = ["scan/simulator.log"]


class _Scan(threading.Thread):
    """:func:`usd_brdf.device.acquire.acquire` in the background; ``result`` or ``error`` when done."""

    def __init__(self, url: str, plan, out: Path):
        super().__init__(name="demo-scan", daemon=True)  # the simulator's end ends a scan left running
        self.url, self.plan, self.out = url, plan, out
        self.result, self.error = None, None

    def run(self) -> None:
        from ..device.acquire import acquire
        from ..device.driver import Reflectometer

        try:
            device = Reflectometer(self.url, timeout=REPLY_TIMEOUT_S, sample_timeout=SAMPLE_TIMEOUT_S)
            try:
                self.result = acquire(device, self.plan, self.out, sample=SAMPLE, operator=OPERATOR)
            finally:
                device.close()
        except Exception as exc:  # noqa: BLE001 - reported by acquire_finish, in the main thread
            self.error = exc


def acquire_finish(ctx: Context) -> None:
    scan_thread, started = ctx.values["scan"]
    scan = ctx.folder("scan")
    with ctx.run.stage("acquire: the scan") as st:
        scan_thread.join()
        if scan_thread.error is not None:
            raise DemoError(f"stage acquire: the scan failed: {scan_thread.error}")
        st.command = "(waits for the background scan)"
        ctx.run.done(st, scan_thread.result)
        st.summary += f"; {time.perf_counter() - started:.0f} s from the start of the scan"
        st.outputs = ["scan/raw.npz", "scan/journal.jsonl"]
    ctx.keep("measurement", "raw samples (RawSamples .npz)", scan / "raw.npz")
    ctx.keep("measurement", "the scan's journal (JSON lines)", scan / "journal.jsonl")


def clean(ctx: Context) -> None:
    from ..edit.clean import clean_file

    raw, out = ctx.path("scan", "raw.npz"), ctx.path("scan", "clean.npz")
    with ctx.run.stage("clean") as st:
        ctx.run.command(st, "clean", raw, "--out", out)
        ctx.run.done(st, clean_file(raw, out))
        st.outputs = ["scan/clean.npz", "scan/clean.edits.json"]
    ctx.keep("measurement", "cleaned samples", out)
    ctx.keep("measurement", "edit list (outliers flagged)", ctx.path("scan", "clean.edits.json"))


def resample(ctx: Context) -> None:
    from ..resample.files import resample_file

    clean_npz, table = ctx.path("scan", "clean.npz"), ctx.path("scan", f"{MATERIAL}.exr")
    with ctx.run.stage("resample (NURBS)") as st:
        ctx.run.command(st, "resample", clean_npz, "--grid", ctx.settings.grid, "--out", table)
        ctx.run.done(st, resample_file(clean_npz, ctx.settings.grid, table))
        st.outputs = [ctx.run.rel(table)]
    ctx.keep("table", "resampled table (EXR table layout)", table)


def figures(ctx: Context) -> None:
    from ..raw import read_raw_npz
    from ..table.formats import read_table
    from ..viz.plots import plot
    from ..viz.view import write_view

    clean_npz, table_path = ctx.path("scan", "clean.npz"), ctx.path("scan", f"{MATERIAL}.exr")
    samples, table = read_raw_npz(clean_npz), read_table(table_path)
    incident = (np.radians(45.0), 0.0)
    with ctx.run.stage("figures and views") as st:
        for kind, with_table in (("runs", False), ("polar", False), ("coverage", False), ("compare", True)):
            out = ctx.path("figures", f"raw_{kind}.png")
            ctx.run.command(st, "plot", clean_npz, "--kind", kind, "--incident", "45,0", "--out", out,
                            *(("--table", table_path) if with_table else ()))
            plot(kind, samples, out, incident=incident, log=True, table=table if with_table else None)
            ctx.keep("figures", f"raw samples: {kind}" + (" (with the table)" if with_table else ""), out)
        lobe = ctx.path("figures", "table_lobe.png")
        ctx.run.command(st, "plot", table_path, "--kind", "lobe", "--incident", "45,0", "--out", lobe)
        plot("lobe", table, lobe, incident=incident, log=True)
        ctx.keep("figures", "table: lobe at 45,0", lobe)
        for what, src, data in (("raw", clean_npz, samples), ("table", table_path, table)):
            out = ctx.path("views", f"{what}_view.html")
            ctx.run.command(st, "view", src, "--out", out)
            write_view(data, out, name=Path(src).stem)
            ctx.keep("views", f"interactive {what} view", out)
        st.summary = "5 figures, 2 interactive views"


# --- assets ------------------------------------------------------------------------


def publish(ctx: Context) -> None:
    from ..usd.publish import publish as publish_table
    from ..usd.validate import validate_file

    table = ctx.path("scan", f"{MATERIAL}.exr")
    with ctx.run.stage("publish") as st:
        ctx.run.command(st, "publish", table, "--name", MATERIAL, "--out", ctx.folder("assets"))
        published = ctx.run.done(st, publish_table(table, MATERIAL, ctx.folder("assets")))
        asset = published.root_layer
        ctx.run.command(st, "validate", asset)
        check = validate_file(asset)
        if check.errors:
            raise DemoError(f"stage publish: {check.summary()}: {check.lines()[0]}")
        st.summary += f"; validate: {'clean' if not check.findings else 'warnings'}"
        st.outputs = [ctx.run.rel(asset)]
    ctx.keep("usd", "material asset (MeasuredBrdfAPI, versioned)", asset)


def bind(ctx: Context) -> None:
    from ..usd.bind import bind_file

    shot = ctx.assets / "shot" / "shot.usda"
    material = ctx.path("assets", MATERIAL, f"{MATERIAL}.usda")
    bound = ctx.path("shot", "shot_silk.usda")
    with ctx.run.stage("bind") as st:
        ctx.run.command(st, "bind", "--shot", shot, "--material", material, "--prim", CLOTH_PRIM, "--out", bound)
        ctx.run.done(st, bind_file(shot, material, [CLOTH_PRIM], bound))
        st.outputs = [ctx.run.rel(bound)]
    ctx.keep("usd", "shot with the silk bound to the cloth", bound)


# --- the set's light ---------------------------------------------------------------


def _bracket(ctx: Context, truth: np.ndarray, ball, name: str, seed: int) -> tuple[list[Path], Path]:
    """The photographer's bracket of one mirror-ball view: 8-bit PNGs and their times file."""
    import OpenImageIO as oiio

    from ..imageio import write_image
    from ..lighting.mirrorball import render_ball
    from .photography import shoot_bracket

    frames, times = shoot_bracket(render_ball(truth, ball, ctx.settings.ball_px).astype(np.float64), seed=seed)
    names = []
    for k, frame in enumerate(frames):
        path = ctx.path("set", name, f"ball_{k:02d}.png")
        write_image(path, frame, oiio.UINT8)
        names.append(path)
    times_file = ctx.path("set", name, "times.txt")
    times_file.write_text("".join(f"{p.name} {t:.10g}\n" for p, t in zip(names, times)))
    return names, times_file


def probe(ctx: Context) -> None:
    """Bracketed photographs of a mirror ball from two directions 90 degrees apart (each
    fills the other's blind spot), synthesised from the shipped probe; merged, unwrapped
    and scaled to the gaffer's incident-light meter reading."""
    import OpenImageIO as oiio

    from ..imageio import write_image
    from ..latlong import read_latlong
    from ..lighting.files import BallView, merge_bracket_file, unwrap_probe_file
    from ..lighting.headers import METER, linear_rgb
    from ..lighting.meter import LUMA_REC709, illuminance, scale_to_reading
    from ..lighting.mirrorball import Ball

    original = ctx.assets / "hdri" / "courtyard.exr"
    size = ctx.settings.ball_px
    with ctx.run.stage("light probe") as st:
        truth = read_latlong(str(original)).astype(np.float64)
        balls, merged, notes = [], [], []
        for k, view in enumerate(BALL_VIEWS):
            ball = Ball((size / 2.0, size / 2.0), size / 2.0 - 12.0, view)
            names, times_file = _bracket(ctx, truth, ball, f"bracket_{'ab'[k]}", seed=k)
            hdr = ctx.path("set", f"ball_{'ab'[k]}.exr")
            figures = ctx.folder("set", f"figures_{'ab'[k]}")
            ctx.run.command(st, "probe", "merge", *names, "--times", times_file, "--out", hdr, "--figures", figures)
            notes.append(merge_bracket_file(names, hdr, times=times_file, figures=figures).detail())
            balls.append((ball, names))
            merged.append(hdr)
        st.command = (f"(the set photographer: a {size} px mirror ball from {len(BALL_VIEWS)} directions, "
                      f"{len(balls[0][1])} 8-bit frames each over 20 stops, unknown response)\n" + st.command)
        (a, _), (b, _) = balls
        unwrapped = ctx.path("set", "probe_unwrapped.exr")
        ctx.run.command(st, "probe", "unwrap", merged[0], "--center", f"{a.center[0]:g},{a.center[1]:g}", "--radius",
                        f"{a.radius:g}", "--view-dir", _csv(a.view_dir), "--second", merged[1], "--second-center",
                        f"{b.center[0]:g},{b.center[1]:g}", "--second-radius", f"{b.radius:g}", "--second-view-dir",
                        _csv(b.view_dir), "--width", ctx.settings.probe_width, "--out", unwrapped,
                        "--figure", ctx.path("set", "probe.png"))
        views = [BallView(str(m), tuple(x.center), x.radius, tuple(x.view_dir)) for m, x in zip(merged, (a, b))]
        unwrap_note = unwrap_probe_file(views, unwrapped, width=ctx.settings.probe_width,
                                        figure=ctx.path("set", "probe.png")).detail()
        reading = illuminance(truth)                    # the colour meter at the subject, dome up
        scaled, scale = scale_to_reading(read_latlong(str(unwrapped)), reading)
        lux = float(reading @ LUMA_REC709)
        probe_exr = ctx.path("set", "probe.exr")
        write_image(probe_exr, scaled.astype(np.float32), oiio.FLOAT, ("R", "G", "B"),
                    linear_rgb("Linear Rec.709 (sRGB)", METER, {"irradiance_up_rgb": reading.tolist(),
                                                                "scale_rgb": scale.tolist(), "source": unwrapped.name}))
        st.command += (f"\n(the gaffer's colour meter, dome up: E = {_csv(reading)} per channel, {lux:.4g} "
                       f"luminance-weighted; the probe scaled x{_csv(scale)} to it)")
        st.summary = f"{notes[0]}; {unwrap_note}; meter E_up {lux:.4g}, scale {_csv(np.round(scale, 5))}"
        st.outputs = ["set/bracket_a/", "set/bracket_b/", "set/ball_a.exr", "set/ball_b.exr", "set/probe.exr"]
    names = balls[0][1]
    ctx.keep("lighting", "bracket frame (longest exposure)", names[0])
    ctx.keep("lighting", "bracket frame (middle)", names[len(names) // 2])
    ctx.keep("lighting", "second view (middle)", balls[1][1][len(names) // 2])
    ctx.keep("lighting", "recovered response", ctx.path("set", "figures_a", "response.png"))
    ctx.keep("lighting", "merged exposures", ctx.path("set", "figures_a", "exposures.png"))
    ctx.keep("lighting", "reconstructed probe (filled directions outlined)", ctx.path("set", "probe.png"))
    ctx.keep("lighting", "reconstructed probe (EXR)", probe_exr)


def _csv(v) -> str:
    return ",".join(f"{x:g}" for x in v)


def relight(ctx: Context) -> None:
    """The bound shot with its dome's texture replaced by the reconstructed probe."""
    from pxr import Sdf

    lit = ctx.path("shot", "shot_silk_set_probe.usda")
    with ctx.run.stage("relight the shot") as st:
        layer = Sdf.Layer.CreateAnonymous(".usda")
        layer.subLayerPaths.append("./shot_silk.usda")
        dome = Sdf.CreatePrimInLayer(layer, "/Shot/Lights/Dome")
        dome.specifier = Sdf.SpecifierOver
        for parent in (dome.nameParent, dome.nameParent.nameParent):
            parent.specifier = Sdf.SpecifierOver
        attr = Sdf.AttributeSpec(dome, "inputs:texture:file", Sdf.ValueTypeNames.Asset)
        attr.default = Sdf.AssetPath("../set/probe.exr")
        layer.defaultPrim = "Shot"
        from ..atomic import write_bytes_atomic

        write_bytes_atomic(lit, layer.ExportToString().encode())
        st.command = "(an override layer: /Shot/Lights/Dome inputs:texture:file = ../set/probe.exr)"
        st.summary = f"wrote {ctx.run.rel(lit)}"
        st.outputs = [ctx.run.rel(lit)]
    ctx.keep("usd", "shot lit by the reconstructed probe", lit)


# --- renders -----------------------------------------------------------------------


SEEDS = {"measured": 1, "plastic": 2, "truth": 3, "openpbr": 4}


def _render(ctx: Context, st, scene: Path, name: str, spp: int, context: str = "usdBrdf",
            model: str | None = None) -> Path:
    """``usd-brdf render`` of ``scene`` into renders/NAME.exr and .png (OCIO default display/view)."""
    from ..models import get_model
    from ..render.files import render_to_file
    from ..render.tracer import RenderSettings

    out, png = ctx.path("renders", f"{name}.exr"), ctx.path("renders", f"{name}.png")
    res = ctx.settings.res
    extra = (("--render-context", context) if context != "usdBrdf" else ()) + \
        (("--model", f"{MATERIAL_PRIM}={model}") if model else ())
    ctx.run.command(st, "render", scene, "--out", out, "--res", res, res, "--spp", spp, "--seed", SEEDS[name],
                    "--display", png, *extra)
    settings = RenderSettings(res, res, spp, SEEDS[name], 8, os.cpu_count() or 1)
    ctx.run.done(st, render_to_file(scene, out, settings, overrides={MATERIAL_PRIM: get_model(model)} if model else None,
                                    render_context=context, display=png,
                                    progress_factory=ctx.run.progress(f"render {name}", "path")))
    return out


def render_measured(ctx: Context) -> None:
    with ctx.run.stage("render: measured") as st:
        _render(ctx, st, ctx.path("shot", "shot_silk_set_probe.usda"), "measured", ctx.settings.spp)
        st.outputs = ["renders/measured.exr"]
    ctx.keep("renders", "measured table, reconstructed probe", ctx.path("renders", "measured.png"))


def render_plastic(ctx: Context) -> None:
    with ctx.run.stage("render: UsdPreviewSurface fallback") as st:
        _render(ctx, st, ctx.path("shot", "shot_silk_set_probe.usda"), "plastic", ctx.settings.spp,
                context="universal")
        st.outputs = ["renders/plastic.exr"]
    ctx.keep("renders", "UsdPreviewSurface fallback, reconstructed probe", ctx.path("renders", "plastic.png"))


def render_openpbr(ctx: Context) -> None:
    with ctx.run.stage("render: OpenPBR Surface fit (mtlx)") as st:
        _render(ctx, st, ctx.path("shot", "shot_silk_set_probe.usda"), "openpbr", ctx.settings.spp, context="mtlx")
        st.outputs = ["renders/openpbr.exr"]
    ctx.keep("renders", "OpenPBR Surface fit (mtlx context), reconstructed probe", ctx.path("renders", "openpbr.png"))


def photograph(ctx: Context) -> None:
    """The reference photograph: the ground-truth fabric under the original probe, through the camera."""
    import OpenImageIO as oiio

    from ..imageio import read_rgb, write_image
    from ..render.render import coverage
    from ..render.scene import load_scene
    from ..render.tracer import RenderSettings, Tracer
    from .photography import PLATE_COLORSPACE, exposure_for
    from .photography import photograph as shoot

    with ctx.run.stage("photograph") as st:
        scene = _truth_shot(ctx)
        truth = _render(ctx, st, scene, "truth", ctx.settings.photo_spp, model=PRESET)
        radiance, spec = read_rgb(truth, "ground-truth render", DemoError)
        res = ctx.settings.res
        matte = coverage(Tracer(load_scene(scene)), RenderSettings(res, res, 1, seed=5), [MATERIAL_PRIM])
        from scipy.ndimage import binary_erosion

        mask = binary_erosion(matte > 0.999, iterations=MATTE_EROSION_PX)   # no silhouette pixels
        mask_png = ctx.path("renders", "cloth_mask.png")
        write_image(mask_png, (mask * 255).astype(np.uint8), oiio.UINT8)
        exposure = exposure_for(radiance, mask)
        working = spec.get_string_attribute("usdBrdf:colorSpace")
        plate = ctx.path("renders", "plate.png")
        write_image(plate, shoot(radiance, working, exposure, seed=11), oiio.UINT8, None,
                    {"oiio:ColorSpace": PLATE_COLORSPACE, "usdBrdf:colorSpace": PLATE_COLORSPACE,
                     "Software": "usd_brdf demo camera model",
                     "usdBrdf:camera": {"exposure": exposure, "full_well_e": 40000, "read_noise_e": 3}})
        ctx.values["exposure"] = exposure
        st.command += ("\n(the camera: exposure x{:.4g}, shot + read noise, 8-bit {} PNG; "
                       "the cloth matte from primary rays)").format(exposure, PLATE_COLORSPACE)
        st.summary = (f"plate {res}x{res} 8-bit, {PLATE_COLORSPACE}, exposure x{exposure:.4g} "
                      f"({np.log2(exposure):+.2f} stops); cloth {mask.mean():.0%} of the frame")
        st.outputs = ["renders/plate.png", "renders/cloth_mask.png"]
    ctx.keep("renders", "the photograph (plate, 8-bit sRGB)", plate)
    ctx.keep("renders", "cloth matte (the approval region)", mask_png)


def _truth_shot(ctx: Context) -> Path:
    """The real world of the demo: the shipped shot with the cloth bound to a Material
    that only the ground-truth model renders (``--model``); nothing measured is in it."""
    from ..atomic import write_bytes_atomic
    from .photography import truth_layer_text

    path = ctx.path("shot", "shot_truth.usda")
    sublayer = Path(os.path.relpath(ctx.assets / "shot" / "shot.usda", path.parent)).as_posix()
    write_bytes_atomic(path, truth_layer_text(sublayer, MATERIAL_PRIM, CLOTH_PRIM).encode())
    ctx.keep("usd", "the photograph's world (ground truth bound to the cloth)", path)
    return path


# --- approval ----------------------------------------------------------------------


def _compare(ctx: Context, name: str, title: str):
    from ..compare.compare import compare
    from .photography import PLATE_COLORSPACE

    out = ctx.folder("approval", name)
    cg, plate, mask = ctx.path("renders", f"{name}.exr"), ctx.path("renders", "plate.png"), \
        ctx.path("renders", "cloth_mask.png")
    with ctx.run.stage(f"compare: {name}") as st:
        ctx.run.command(st, "compare", "--cg", cg, "--photo", plate, "--photo-colorspace", PLATE_COLORSPACE,
                        "--mask", mask, "--exposure-match", "frame", "--out", out)
        report = compare(cg, plate, out, photo_colorspace=PLATE_COLORSPACE, mask=str(mask), exposure_match="frame")
        m = report.frame.metrics
        st.summary = (f"{report.verdict.upper()}: FLIP mean {m.flip_mean:.4f}, dE00 mean {m.de2000_mean:.3f}, "
                      f"exposure matched on the frame: {report.exposure_match.stops:+.3f} stops")
        st.outputs = [f"approval/{name}/report.html"]
    ctx.keep("approval", title, out / "report.html")
    ctx.values[name] = report
    return report


def compare_measured(ctx: Context) -> None:
    _compare(ctx, "measured", "measured vs photograph")


def compare_plastic(ctx: Context) -> None:
    _compare(ctx, "plastic", "UsdPreviewSurface fallback vs photograph")


def compare_openpbr(ctx: Context) -> None:
    _compare(ctx, "openpbr", "OpenPBR Surface fit vs photograph")


def side_by_side(ctx: Context) -> None:
    from .figure import side_by_side as draw

    out = ctx.path("side_by_side.png")
    with ctx.run.stage("side-by-side") as st:
        draw(out, ctx.path("renders", "plate.png"), ctx.path("approval", "measured", "cg.png"),
             ctx.path("approval", "plastic", "cg.png"), ctx.values["measured"], ctx.values["plastic"],
             ctx.path("approval", "openpbr", "cg.png"), ctx.values["openpbr"])
        st.command = "(photograph | measured | UsdPreviewSurface | OpenPBR, through the report's display/view)"
        st.summary = f"wrote {ctx.run.rel(out)}"
        st.outputs = ["side_by_side.png"]
    ctx.keep("approval", "side by side", out)


STAGES = (acquire_start, probe, photograph, acquire_finish, clean, resample, figures, publish, bind, relight,
          render_measured, render_plastic, render_openpbr, compare_measured, compare_plastic, compare_openpbr,
          side_by_side)

RATIO_REQUIRED = 2.0


OPENPBR_TARGET = 0.6      # issue 19: OpenPBR FLIP at most 0.6x the UsdPreviewSurface's (reported, not required)


def the_point(ctx: Context) -> dict:
    """Does the measured material pass, with FLIP and CIEDE2000 at least 2x below the best
    fallback's (per metric, the better of the UsdPreviewSurface and, when rendered, the
    OpenPBR fit)?"""
    from dataclasses import asdict

    def metrics(report):
        return {"verdict": report.verdict, **asdict(report.frame.metrics), "exposure_stops": report.exposure_match.stops}

    m, p = metrics(ctx.values["measured"]), metrics(ctx.values["plastic"])
    fallbacks = {"plastic": p}
    point = {"required_ratio": RATIO_REQUIRED, "measured": m, "plastic": p,
             "plate_exposure": ctx.values.get("exposure")}
    if ctx.values.get("openpbr") is not None:
        o = metrics(ctx.values["openpbr"])
        fallbacks["openpbr"] = point["openpbr"] = o
        point["openpbr_vs_plastic"] = {k: o[k] / max(p[k], 1e-12) for k in ("flip_mean", "de2000_mean")}
        point["openpbr_target"] = OPENPBR_TARGET
    best = {k: min(fallbacks, key=lambda name: fallbacks[name][k]) for k in ("flip_mean", "de2000_mean")}
    ratios = {k: fallbacks[best[k]][k] / max(m[k], 1e-12) for k in best}
    holds = m["verdict"] == "pass" and all(r >= RATIO_REQUIRED for r in ratios.values())
    return {"holds": bool(holds), **point, "ratios": ratios, "best_fallback": best}
