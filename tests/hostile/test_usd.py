"""Hostile USD inputs for validate, bind, render and approve: empty and special files as
layers or tables, paths out of the asset root or the --confine folders (never opened: the
file outside is a FIFO that would block whoever opened it), self-references, cycles, deep
nesting, a small crate file declaring 30 M triangles, and bad render options. Each is one
line naming the file and the problem, the documented exit code, no traceback, no hang,
and (in a child process) under the memory budget."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usd_brdf.cli import ExitCode
from tests.conftest import REPO, run_cli
from tests.hostile.util import CHILD, HANG_SECONDS, MEMORY_MB, SPECIAL, special_file

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

MATERIAL = """#usda 1.0
(
    defaultPrim = "m"
{meta}
)
def Material "m" (
    prepend apiSchemas = ["MeasuredBrdfAPI"]
)
{{
    asset inputs:usdBrdf:table = @{table}@
}}
"""

SHOT = """#usda 1.0
(
    defaultPrim = "Shot"
{meta}
)
def Xform "Shot"
{{
    def Mesh "Cloth"
    {{
    }}
}}
"""

SCENE = """#usda 1.0
(
    defaultPrim = "World"
{meta}
)
def Xform "World"
{{
    def Camera "Camera"
    {{
        double3 xformOp:translate = (0, 0, 5)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
    def Mesh "Quad"
    {{
        int[] faceVertexCounts = {counts}
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    }}
    def DomeLight "Dome"
    {{
        asset inputs:texture:file = @{dome}@
    }}
}}
"""


def sublayers(*paths: str) -> str:
    return "    subLayers = [" + ", ".join(f"@{p}@" for p in paths) + "]" if paths else ""


def write(path: Path, text: str | bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def table(path: Path) -> Path:
    from usd_brdf.models import get_model
    from usd_brdf.table import BrdfTable
    from usd_brdf.table.formats import write_table

    path.parent.mkdir(parents=True, exist_ok=True)
    write_table(BrdfTable.from_model(get_model("cotton_shirt"), "incidentOutgoingIsotropic", (4, 8, 8)), path)
    return path


@pytest.fixture
def asset(tmp_path) -> Path:
    """A material asset folder with its table, and a FIFO outside it (opening it would block)."""
    root = tmp_path / "asset"
    table(root / "t.exr")
    os.mkfifo(tmp_path / "outside.usda")
    os.mkfifo(tmp_path / "outside.exr")
    return root


def material(root: Path, table_path: str = "./t.exr", *subs: str, name: str = "m.usda") -> Path:
    return write(root / name, MATERIAL.format(meta=sublayers(*subs), table=table_path))


def run_child(tmp_path: Path, *argv, timeout: float = HANG_SECONDS) -> tuple[int, str, str, float]:
    """``usd-brdf argv...`` in a child: (exit code, stdout, stderr, peak MB); a hang fails the test."""
    report = tmp_path / f"child-{time.monotonic_ns()}.json"
    proc = subprocess.run([sys.executable, "-c", CHILD, str(report), *map(str, argv)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert "Traceback" not in proc.stderr, proc.stderr
    result = json.loads(report.read_text())
    return result["code"], proc.stdout, proc.stderr, result["peak_mb"]


def one_error(err: str, *names) -> str:
    lines = [line for line in err.splitlines() if line.startswith("usd-brdf: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    for name in names:
        assert str(name) in lines[0], f"{name!r} not in {lines[0]!r}"
    return lines[0]


def refused(capsys, *argv, names=()) -> str:
    """In-process: exit 3 with one error line naming ``names``."""
    code, _, err = run_cli(capsys, *argv)
    assert code == ExitCode.BAD_INPUT, err
    return one_error(err, *names)


def findings(capsys, path: Path, rule: str, *names) -> list[str]:
    """In-process validate: exit 11, error lines of ``rule`` naming ``names``."""
    code, out, err = run_cli(capsys, "validate", path)
    assert code == ExitCode.FAIL, out + err
    lines = [line for line in out.splitlines() if line.startswith("error:") and f": {rule}: " in line]
    assert lines, out
    for name in names:
        assert any(str(name) in line for line in lines), f"{name!r} not in {lines}"
    return lines


# --- validate: the root layer ----------------------------------------------------------

def test_validate_an_empty_root_layer_is_an_error(capsys, tmp_path):
    findings(capsys, write(tmp_path / "empty.usda", "#usda 1.0\n"), "root-layer", "empty")


def test_validate_a_root_without_default_prim_is_an_error(capsys, tmp_path):
    path = write(tmp_path / "nodefault.usda", '#usda 1.0\ndef Xform "A"\n{\n}\n')
    findings(capsys, path, "default-prim", "no defaultPrim")


def test_validate_a_material_asset_whose_default_prim_is_not_a_material(capsys, asset):
    text = MATERIAL.format(meta="", table="./t.exr").replace('def Material "m"', 'def Xform "m"')
    findings(capsys, write(asset / "m.usda", text), "default-prim", "must be a Material", "Xform")


@pytest.mark.parametrize("content", [b"", b"\xff\xfe\x00garbage\x80", b"#usda 1.0\ndef Xform \"A\" {\n"],
                         ids=["empty", "binary", "cut"])
def test_validate_an_unreadable_root_is_bad_input(capsys, tmp_path, content):
    path = write(tmp_path / "bad.usda", content)
    refused(capsys, "validate", path, names=[path])


@pytest.mark.parametrize("kind", SPECIAL)
def test_special_files_as_the_root_layer(tmp_path, kind):
    path = special_file(tmp_path, kind, ".usda")
    for command in (["validate", path], ["render", path, "--out", tmp_path / "x.exr"]):
        code, _, err, peak = run_child(tmp_path, *command)
        assert code == ExitCode.BAD_INPUT and peak < MEMORY_MB, err
        one_error(err, path.name)


# --- validate: layers named by the asset -------------------------------------------------

def test_a_fifo_sublayer_is_reported_not_opened(capsys, asset):
    os.mkfifo(asset / "fifo.usda")
    path = material(asset, "./t.exr", "./fifo.usda")
    code, out, err, _ = run_child(asset, "validate", path)
    assert code == ExitCode.FAIL and "@./fifo.usda@ is a FIFO, not a regular file" in out, out + err


@pytest.mark.parametrize("authored, message", [
    ("../outside.usda", "climbs out of the asset root"),
    ("{tmp}/outside.usda", "is absolute"),
    ("./link.usda", "(symlinks followed), outside the asset root"),
    ("file:///etc/passwd", "is a URL"),
], ids=["dotdot", "absolute", "symlink", "url"])
def test_sublayers_outside_the_asset_are_reported_before_opening(tmp_path, asset, authored, message):
    """The layer outside is a FIFO: opening it would block the child past the hang guard."""
    os.symlink(tmp_path / "outside.usda", asset / "link.usda")
    authored = authored.format(tmp=tmp_path)
    path = material(asset, "./t.exr", authored)
    code, out, err, peak = run_child(tmp_path, "validate", path)
    lines = [line for line in out.splitlines() if "asset-inside-root" in line]
    assert code == ExitCode.FAIL and len(lines) == 1 and message in lines[0] and str(path) in lines[0], out + err
    assert peak < MEMORY_MB


@pytest.mark.parametrize("authored", ["../outside.exr", "./link.exr"])
def test_tables_outside_the_asset_are_reported_before_opening(tmp_path, asset, authored):
    os.symlink(tmp_path / "outside.exr", asset / "link.exr")
    path = material(asset, authored)
    code, out, err, _ = run_child(tmp_path, "validate", path)
    assert code == ExitCode.FAIL and "asset-inside-root" in out and authored in out, out + err


def test_a_layer_that_sublayers_itself(capsys, asset):
    path = material(asset, "./t.exr", "./m.usda")
    findings(capsys, path, "asset-inside-root", "@./m.usda@", "self-reference")


def test_a_cycle_of_sublayers(capsys, asset):
    write(asset / "b.usda", f"#usda 1.0\n(\n{sublayers('./c.usda')}\n)\n")
    write(asset / "c.usda", f"#usda 1.0\n(\n{sublayers('./b.usda')}\n)\n")
    path = material(asset, "./t.exr", "./b.usda")
    findings(capsys, path, "asset-inside-root", "c.usda", "cycle of layers (b.usda -> c.usda -> b.usda)")


def test_a_reference_cycle_in_a_shot(capsys, tmp_path):
    write(tmp_path / "a.usda", '#usda 1.0\n(\n    defaultPrim = "A"\n)\ndef Xform "A" (\n    references = @./b.usda@\n)\n{\n}\n')
    write(tmp_path / "b.usda", '#usda 1.0\n(\n    defaultPrim = "B"\n)\ndef Xform "B" (\n    references = @./a.usda@\n)\n{\n}\n')
    findings(capsys, tmp_path / "a.usda", "layer-stack", "b.usda", "cycle")


def test_deeply_nested_layers_are_bounded(capsys, asset):
    for k in range(60):
        write(asset / f"l{k}.usda", f"#usda 1.0\n(\n{sublayers(f'./l{k + 1}.usda')}\n)\n")
    write(asset / "l60.usda", "#usda 1.0\n")
    lines = findings(capsys, material(asset, "./t.exr", "./l0.usda"), "asset-inside-root", "more than the limit")
    assert len(lines) == 1


@pytest.mark.parametrize("content, message", [(b"", "empty"), (b"#usda 1.0\n(((", "l.usda:")],
                         ids=["empty", "broken"])
def test_an_unreadable_sublayer_is_reported(capsys, asset, content, message):
    write(asset / "l.usda", content)
    findings(capsys, material(asset, "./t.exr", "./l.usda"), "asset-inside-root", "@./l.usda@", message)


# --- bind --------------------------------------------------------------------------------

def _bind(capsys, tmp_path, shot: Path, material_path: Path, *names):
    out = tmp_path / "bind.usda"
    line = refused(capsys, "bind", "--shot", shot, "--material", material_path, "--prim", "/Shot/Cloth",
                   "--out", out, names=names)
    assert not out.exists()
    return line


@pytest.mark.parametrize("content", [b"", b"\x00\xffnot usd"], ids=["empty", "binary"])
def test_bind_an_unreadable_or_empty_shot_or_material(capsys, tmp_path, asset, content):
    good_shot = write(tmp_path / "shot.usda", SHOT.format(meta=""))
    bad = write(tmp_path / "bad.usda", content)
    _bind(capsys, tmp_path, bad, material(asset), "bad.usda")
    _bind(capsys, tmp_path, good_shot, bad, "bad.usda")


@pytest.mark.parametrize("case", ["self", "cycle", "directory table", "empty table", "fifo table", "outside"])
def test_bind_refuses_a_material_that_is_not_self_contained(capsys, tmp_path, asset, case):
    shot = write(tmp_path / "shot.usda", SHOT.format(meta=""))
    (asset / "folder.exr").mkdir()
    write(asset / "empty.exr", b"")
    os.mkfifo(asset / "fifo.exr")
    write(asset / "b.usda", f"#usda 1.0\n(\n{sublayers('./m.usda')}\n)\n")
    args, message = {
        "self": (("./t.exr", "./m.usda"), "self-reference"),
        "cycle": (("./t.exr", "./b.usda"), "cycle of layers"),
        "directory table": (("./folder.exr",), "is a directory"),
        "empty table": (("./empty.exr",), "is an empty file"),
        "fifo table": (("./fifo.exr",), "is a FIFO"),
        "outside": (("./t.exr", "../outside.usda"), "climbs out"),
    }[case]
    path = material(asset, *args)
    _bind(capsys, tmp_path, shot, path, "m.usda", message)


def test_bind_a_shot_with_a_fifo_or_a_self_sublayer(tmp_path, asset):
    os.mkfifo(tmp_path / "fifo.usda")
    for subs, message in ((["./fifo.usda"], "is a FIFO"), (["./shot.usda"], "self-reference")):
        shot = write(tmp_path / "shot.usda", SHOT.format(meta=sublayers(*subs)))
        code, _, err, _ = run_child(tmp_path, "bind", "--shot", shot, "--material", material(asset), "--prim",
                                    "/Shot/Cloth", "--out", tmp_path / "bind.usda")
        assert code == ExitCode.BAD_INPUT, err
        one_error(err, "shot.usda", message)


# --- render ------------------------------------------------------------------------------

@pytest.fixture
def dome(tmp_path) -> Path:
    import numpy as np

    from usd_brdf.imageio import write_image
    import OpenImageIO as oiio

    path = tmp_path / "scene" / "dome.exr"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_image(path, np.full((4, 8, 3), 0.5, np.float32), oiio.FLOAT)
    return path


def scene(folder: Path, dome_path: str = "./dome.exr", counts: str = "[4]", *subs: str) -> Path:
    return write(folder / "scene.usda", SCENE.format(meta=sublayers(*subs), counts=counts, dome=dome_path))


def test_render_confined_renders_a_contained_scene(capsys, tmp_path, dome):
    path = scene(dome.parent)
    code, _, err = run_cli(capsys, "render", path, "--out", tmp_path / "x.exr", "--res", "4", "4", "--spp", "1",
                           "--confine", dome.parent)
    assert code == ExitCode.OK, err


@pytest.mark.parametrize("case", ["dome outside", "dome absolute", "sublayer outside", "symlink out", "scene"])
def test_render_confine_refuses_files_outside_before_opening(tmp_path, dome, case):
    """The files outside are FIFOs (a blocked open would trip the hang guard)."""
    folder = dome.parent
    os.mkfifo(tmp_path / "dome.exr")
    os.mkfifo(tmp_path / "sub.usda")
    os.symlink(tmp_path / "dome.exr", folder / "link.exr")
    args, names = {
        "dome outside": ((folder, "../dome.exr"), ["scene.usda", "@../dome.exr@", "climbs out"]),
        "dome absolute": ((folder, str(tmp_path / "dome.exr")), ["scene.usda", "climbs out"]),
        "sublayer outside": ((folder, "./dome.exr", "[4]", "../sub.usda"), ["@../sub.usda@", "climbs out"]),
        "symlink out": ((folder, "./link.exr"), ["@./link.exr@", "symlinks followed"]),
        "scene": ((tmp_path / "elsewhere",), ["scene.usda", "outside the --confine folders"]),
    }[case]
    path = scene(*args)
    code, _, err, peak = run_child(tmp_path, "render", path, "--out", tmp_path / "x.exr", "--res", "4", "4",
                                   "--spp", "1", "--confine", folder)
    assert code == ExitCode.BAD_INPUT and peak < MEMORY_MB, err
    one_error(err, *names)


def test_render_a_fifo_sublayer_without_confine(tmp_path, dome):
    os.mkfifo(dome.parent / "fifo.usda")
    path = scene(dome.parent, "./dome.exr", "[4]", "./fifo.usda")
    code, _, err, _ = run_child(tmp_path, "render", path, "--out", tmp_path / "x.exr")
    assert code == ExitCode.BAD_INPUT, err
    one_error(err, "@./fifo.usda@", "is a FIFO")


def test_render_a_face_count_over_the_limit_before_reading_points(capsys, tmp_path, dome):
    path = scene(dome.parent, "./dome.exr", "[100000000]")
    refused(capsys, "render", path, "--out", tmp_path / "x.exr", names=["/World/Quad", "99,999,998 triangles",
                                                                         "--max-triangles"])
    path = scene(dome.parent, "./dome.exr", "[4]")
    refused(capsys, "render", path, "--out", tmp_path / "x.exr", "--max-triangles", "1",
            names=["2 triangles", "limit of 1"])


MAKE_CRATE = r"""
import sys
import numpy as np
from pxr import Usd, UsdGeom, Vt
stage = Usd.Stage.CreateNew(sys.argv[1])
stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
cam = UsdGeom.Camera.Define(stage, "/World/Camera")
mesh = UsdGeom.Mesh.Define(stage, "/World/Mesh")
mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(30_000_000, 3, np.int32)))
mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray([0, 1, 2]))
mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
stage.Save()
"""


def test_a_small_usdc_declaring_30_m_triangles_is_refused_from_its_headers(tmp_path):
    path = tmp_path / "big.usdc"
    subprocess.run([sys.executable, "-c", MAKE_CRATE, str(path)], check=True, timeout=300,
                   env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert path.stat().st_size < 1 << 20
    code, _, err, peak = run_child(tmp_path, "render", path, "--out", tmp_path / "x.exr")
    assert code == ExitCode.BAD_INPUT and peak < MEMORY_MB, (err, peak)
    one_error(err, "big.usdc", "30,000,000 elements", "--max-triangles")


@pytest.mark.parametrize("option, value", [("--max-depth", "-1"), ("--threads", "-3"), ("--workers", "0"),
                                           ("--max-triangles", "0"), ("--threads", "two")])
def test_render_options_out_of_range_are_usage_errors(capsys, tmp_path, option, value):
    with pytest.raises(SystemExit) as info:
        run_cli(capsys, "render", tmp_path / "s.usda", "--out", tmp_path / "x.exr", option, value)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert info.value.code == ExitCode.USAGE and len(lines) == 1 and option in lines[0], err


# --- approve -----------------------------------------------------------------------------

MANIFEST = """[[entry]]
name = "a"
scene = "{scene}"
photo = "{photo}"
"""


@pytest.mark.parametrize("kind", SPECIAL)
def test_approve_a_special_file_as_the_manifest(tmp_path, kind):
    path = special_file(tmp_path, kind, ".toml")
    code, _, err, peak = run_child(tmp_path, "approve", path, "--out", tmp_path / "review")
    assert code == ExitCode.BAD_INPUT and peak < MEMORY_MB, err
    one_error(err, path.name)


@pytest.mark.parametrize("case", ["photo outside", "scene outside", "photo fifo", "deep toml", "binary"])
def test_approve_manifest_paths_are_confined_to_its_folder(capsys, tmp_path, case):
    folder = tmp_path / "show"
    write(folder / "scene.usda", "#usda 1.0\n")
    write(folder / "photo.exr", b"x")
    write(tmp_path / "photo.exr", b"x")
    os.mkfifo(folder / "fifo.exr")
    text, names = {
        "photo outside": (MANIFEST.format(scene="scene.usda", photo="../photo.exr"), ["photo", "outside the confine"]),
        "scene outside": (MANIFEST.format(scene="/etc/hostname", photo="photo.exr"), ["scene", "outside the confine"]),
        "photo fifo": (MANIFEST.format(scene="scene.usda", photo="fifo.exr"), ["photo", "a FIFO"]),
        "deep toml": ("a = " + "[" * 5000 + "]" * 5000, ["not valid TOML"]),
        "binary": (b"\xff\xfe[[entry]]", ["not UTF-8"]),
    }[case]
    manifest = write(folder / "approvals.toml", text)
    refused(capsys, "approve", manifest, "--out", tmp_path / "review", names=["approvals.toml", *names])


def test_approve_confine_widens_the_roots(capsys, tmp_path):
    from usd_brdf.compare.approve import load_manifest

    folder = tmp_path / "show"
    write(folder / "scene.usda", "#usda 1.0\n")
    write(tmp_path / "plates" / "photo.exr", b"x")
    manifest = write(folder / "approvals.toml", MANIFEST.format(scene="scene.usda", photo="../plates/photo.exr"))
    entries = load_manifest(manifest, [folder, tmp_path / "plates"])
    assert entries[0]["photo"] == str((tmp_path / "plates" / "photo.exr").resolve())


# --- properties ----------------------------------------------------------------------------

SEGMENTS = st.lists(st.sampled_from(["..", ".", "a", "b", "link", "t.exr", "out.exr"]), min_size=1, max_size=6)


@FAST
@given(parts=SEGMENTS, absolute=st.booleans())
def test_any_authored_table_path_is_inside_or_reported(tmp_path, parts, absolute):
    """Whatever the path, the walk either reports it or its real location is inside the root."""
    from usd_brdf.usd.layers import walk

    root = tmp_path / "prop" / "root"
    if not root.exists():
        table(root / "t.exr")
        (root / "a" / "b").mkdir(parents=True)
        table(tmp_path / "prop" / "out.exr")
        os.symlink(tmp_path / "prop", root / "link")
        os.symlink(tmp_path / "prop", root / "a" / "link")
    authored = ("/" if absolute else "./") + "/".join(parts)
    layer = material(root, authored, name="p.usda")
    result = walk(layer, [root], relative_only=True)
    assert all(p.resolve().is_relative_to(root.resolve()) for p in result.assets)
    if not result.assets:
        assert result.problems and all(authored in p.line() for p in result.problems)


@FAST
@given(data=st.binary(max_size=400) | st.text(max_size=400).map(lambda t: "#usda 1.0\n" + t))
def test_any_bytes_as_a_layer_are_a_verdict_or_one_line(tmp_path, data):
    from usd_brdf.errors import UsdBrdfError
    from usd_brdf.usd.validate import validate_file

    path = write(tmp_path / "any.usda", data if isinstance(data, bytes) else data.encode())
    try:
        result = validate_file(path)
    except UsdBrdfError as exc:
        assert "\n" not in str(exc) and "any.usda" in str(exc)
    else:
        assert result.verdict in ("pass", "warn", "fail")


@pytest.fixture(scope="module")
def small_crate(tmp_path_factory) -> bytes:
    from pxr import Sdf, Usd, UsdGeom, Vt

    path = tmp_path_factory.mktemp("crate") / "m.usdc"
    stage = Usd.Stage.CreateNew(str(path))
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray([3] * 50))
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray([0, 1, 2] * 50))
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    anim = mesh.GetPrim().CreateAttribute("anim", Sdf.ValueTypeNames.IntArray)
    anim.Set(Vt.IntArray(list(range(70))), 1.0)
    stage.Save()
    return path.read_bytes()


def test_crate_array_sizes_are_read_from_the_headers(tmp_path, small_crate):
    from usd_brdf.usd.crate import array_sizes

    path = write(tmp_path / "m.usdc", small_crate)
    assert sorted(array_sizes(path, ValueError)) == [3, 50, 70, 150]      # the time sample included


@FAST
@given(flips=st.lists(st.tuples(st.integers(0, 1 << 20), st.integers(1, 255)), min_size=1, max_size=8),
       cut=st.none() | st.integers(8, 1 << 20))
def test_a_damaged_crate_header_is_one_line_or_sizes(tmp_path, small_crate, flips, cut):
    """Bit flips and truncation anywhere: the header reader answers with sizes or one line, never
    a traceback or a hang (USD itself is not asked to read these files)."""
    from usd_brdf.usd import UsdError
    from usd_brdf.usd.crate import array_sizes

    data = bytearray(small_crate)
    for where, value in flips:
        data[where % len(data)] ^= value
    path = write(tmp_path / "d.usdc", bytes(data[:cut]))
    try:
        sizes = array_sizes(path, UsdError)
    except UsdError as exc:
        assert "\n" not in str(exc) and "d.usdc" in str(exc)
    else:
        assert all(isinstance(n, int) and n >= 0 for n in sizes)
