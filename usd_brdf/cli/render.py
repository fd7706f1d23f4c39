"""``usd-brdf render``: path-trace a USD stage to a linear EXR."""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from ..errors import UsdBrdfError
from .codes import ExitCode
from ..progress import EVERY_S, ProgressLines
from .common import at_least, progress_bar


def _overrides(items: list[str] | None) -> dict:
    from ..models import get_model

    overrides = {}
    for item in items or []:
        prim, _, name = item.partition("=")
        if not prim or not name:
            raise UsdBrdfError(f"--model: expected MATERIAL_PATH=MODEL, found {item!r}")
        overrides[prim] = get_model(name)
    return overrides


def _bars(every_s: float):
    """Progress: tqdm in a terminal, else a line every ``every_s`` seconds (logs, farm jobs)."""
    def bar(total: int, initial: int = 0):
        if sys.stderr.isatty():
            return progress_bar(total, "render", "path", initial)
        return ProgressLines(total, "render", "path", initial, every_s=every_s)

    return bar


def _resume_command() -> str:
    """The command line that continues this render: the same arguments with ``--resume``."""
    argv = [a for a in sys.argv[1:] if a != "--resume"]
    return shlex.join(["usd-brdf", *argv, "--resume"])


def cmd_render(args: argparse.Namespace) -> int:
    from ..render.files import render_to_file
    from ..render.progressive import StopOnSignals
    from ..render.tracer import RenderSettings

    width, height = args.res
    settings = RenderSettings(width, height, args.spp, args.seed, args.max_depth, args.threads or os.cpu_count() or 1,
                              sampler=args.sampler, kernel=args.kernel)
    with StopOnSignals() as stop:
        result = render_to_file(args.scene, args.out, settings, camera=args.camera, overrides=_overrides(args.model),
                                aovs=[a for a in (args.aov or "").split(",") if a], ocio=args.ocio,
                                render_context=args.render_context, display=args.display,
                                display_name=args.display_name, view=args.view,
                                progress_factory=_bars(args.progress_every),
                                scheduler=args.scheduler, workers=args.workers, confine=args.confine,
                                max_triangles=args.max_triangles, working_space=args.working_space,
                                resume=args.resume, stop=stop.event, worker_threads=args.worker_threads,
                                checkpoint_s=args.checkpoint)
    print(result.summary())
    if result.partial:
        if result.spp_done:
            print(f"usd-brdf: resume with: {_resume_command()}", file=sys.stderr)
        return ExitCode.INTERRUPTED
    return ExitCode.OK


def add(sub) -> None:
    from ..render.scene_meshes import MAX_TRIANGLES

    r = sub.add_parser("render", help="path-trace a USD stage to a linear EXR (OCIO scene_linear)")
    r.add_argument("scene", help="the USD stage (payloads are loaded)")
    r.add_argument("--out", required=True, help="the EXR to write (linear, working space, with metadata)")
    r.add_argument("--camera", help="the UsdGeom.Camera prim path (default: the first found)")
    r.add_argument("--res", nargs=2, type=int, default=(512, 512), metavar=("W", "H"))
    r.add_argument("--spp", type=int, default=64, help="samples per pixel (default 64)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--sampler", choices=("zsobol", "independent"), default="zsobol",
                   help="sample stream: zsobol (Owen-scrambled Sobol', default) or independent (a hash per number)")
    r.add_argument("--max-depth", type=at_least(0), default=8, help="maximum path length in bounces (default 8)")
    r.add_argument("--kernel", choices=("numba", "numpy"), default="numba",
                   help="per-vertex code: numba (the compiled wavefront, default) or numpy (the readable "
                        "reference path; the same image to float rounding, several times slower)")
    r.add_argument("--confine", action="append", metavar="DIR",
                   help="read only files under DIR (repeatable): the scene, its layers, payloads, tables and "
                        "textures; anything else is refused before it is opened (default: no restriction)")
    r.add_argument("--max-triangles", type=at_least(1), default=MAX_TRIANGLES,
                   help=f"refuse a scene of more triangles, checked before meshes are read (default {MAX_TRIANGLES:,})")
    r.add_argument("--display", help="also write this PNG through the OCIO display/view")
    r.add_argument("--display-name", help="OCIO display for --display (default: the config's)")
    r.add_argument("--view", help="OCIO view for --display (default: the display's)")
    r.add_argument("--aov", help="comma-separated AOV layers in the EXR: albedo, normal, depth")
    r.add_argument("--model", action="append", metavar="MATERIAL=MODEL",
                   help="render a Material with an analytic model from usd_brdf.models (repeatable)")
    r.add_argument("--render-context", choices=("usdBrdf", "universal", "mtlx"), default="usdBrdf",
                   help="usdBrdf: measured shaders first (default); universal: every Material by its "
                        "UsdPreviewSurface fallback, as a renderer without usd_brdf sees it; mtlx: the "
                        "OpenPBR Surface graph (outputs:mtlx:surface), as a MaterialX renderer sees it")
    r.add_argument("--ocio", help="OCIO config URI or path (default: $OCIO, else the pinned built-in)")
    r.add_argument("--working-space", metavar="NAME",
                   help="the linear OCIO colour space to render in, e.g. 'Linear Rec.709 (sRGB)' (default: the "
                        "config's scene_linear role; ACEScg in the built-in config)")
    r.add_argument("--resume", action="store_true",
                   help="continue the partial render at --out (left by Ctrl-C or SIGTERM) to --spp; the result is "
                        "bit-identical to an uninterrupted render; refused unless scene and settings match")
    r.add_argument("--threads", type=at_least(1), help="threads on this machine (default: all cores)")
    where = r.add_mutually_exclusive_group()
    where.add_argument("--workers", type=at_least(1), help="render on a local Dask cluster of N worker processes")
    where.add_argument("--scheduler", help="render on an existing Dask scheduler (tcp://host:port)")
    r.add_argument("--checkpoint", type=float, metavar="S",
                   help="also save the partial render and its resume state every S seconds, so a render killed "
                        "outright (SIGKILL, a lost machine) resumes with --resume (default: only on SIGINT/SIGTERM)")
    r.add_argument("--progress-every", type=float, default=EVERY_S, metavar="S",
                   help=f"without a terminal, a progress line every S seconds (default {EVERY_S:g})")
    r.add_argument("--worker-threads", type=at_least(1), default=1,
                   help="threads per Dask worker task (numba, BLAS, batches; default 1: scale out by workers)")
    r.set_defaults(func=cmd_render)
