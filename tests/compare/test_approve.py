"""usd-brdf approve: a manifest rendered and compared on Dask, a summary page, re-runs
that skip unchanged entries, and the exit status of the worst entry."""

from __future__ import annotations

import json

import pytest

from usd_brdf.cli import ExitCode, EXIT_BAD_INPUT, EXIT_OK
from tests.conftest import SHIPPED_PROBE, run_cli
from tests.render import scenes
from tests.usd.test_bind import GEO, SHOT

RES, SPP = 24, 4


def _photo(scene, path, models=None):
    from usd_brdf.models import get_model
    from usd_brdf.render.film import write_exr
    from usd_brdf.render.render import metadata, render_file
    from usd_brdf.render.tracer import RenderSettings

    overrides = {k: get_model(v) for k, v in (models or {}).items()}
    result = render_file(scene, RenderSettings(RES, RES, SPP, 0, 8, 1), overrides=overrides)
    write_exr(path, result.image, metadata(result, scene, None))
    return path


@pytest.fixture
def batch(capsys, tmp_path):
    from usd_brdf.models import get_model
    from usd_brdf.table import BrdfTable
    from usd_brdf.table.formats import write_table

    probe = SHIPPED_PROBE
    scene = scenes.sphere_in_dome(tmp_path / "sphere.usda", probe=probe)
    (tmp_path / "shot").mkdir()
    (tmp_path / "shot" / "geo.usda").write_text(GEO.replace('def Mesh "Button"', 'def Mesh "Unused"'))
    shot_text = SHOT.replace('    def Xform "Geo" (', '''    def DomeLight "Dome"
    {
    }
    def Camera "Camera"
    {
        float focalLength = 30
        float horizontalAperture = 24
        double3 xformOp:translate = (0.5, 0.5, 2)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Xform "Geo" (''')
    (tmp_path / "shot" / "shot.usda").write_text(shot_text)
    table = tmp_path / "wool.exr"
    write_table(BrdfTable.from_model(get_model("wool_suit"), "incidentOutgoingIsotropic", (6, 12, 12)), table)
    assert run_cli(capsys, "publish", table, "--name", "wool", "--out", tmp_path / "assets")[0] == EXIT_OK
    _photo(scene, tmp_path / "sphere_photo.exr")
    # The wool entry's "photo" is the same frame with a white Lambertian: it must fail.
    from usd_brdf.usd.bind import bind

    bound = bind(tmp_path / "shot" / "shot.usda", tmp_path / "assets" / "wool" / "wool.usda", ["/Shot/Geo/Cloth"],
                 tmp_path / "photo_bind.usda")
    _photo(bound, tmp_path / "wool_photo.exr", models={"/Shot/Materials/wool": "lambert"})
    manifest = tmp_path / "approvals.toml"
    manifest.write_text(f"""
[defaults]
res = [{RES}, {RES}]
spp = {SPP}

[[entry]]
name = "sphere"
scene = "sphere.usda"
photo = "sphere_photo.exr"

[[entry]]
name = "wool"
material = "assets/wool/wool.usda"
shot = "shot/shot.usda"
prims = ["/Shot/Geo/Cloth"]
photo = "wool_photo.exr"
""")
    return tmp_path, manifest


def test_a_batch_renders_compares_summarises_and_skips_what_did_not_change(capsys, batch):
    tmp_path, manifest = batch
    out = tmp_path / "review"
    confine = ("--confine", tmp_path, "--confine", SHIPPED_PROBE.parent)   # the dome is the shipped probe
    code, text, err = run_cli(capsys, "approve", manifest, "--out", out, "--workers", "2", *confine)
    assert code == ExitCode.FAIL, text + err                                    # the wool entry fails
    summary = json.loads((out / "summary.json").read_text())
    verdicts = {r["name"]: (r["verdict"], r["status"]) for r in summary["entries"]}
    assert verdicts == {"sphere": ("pass", "rendered"), "wool": ("fail", "rendered")}
    index = (out / "index.html").read_text()
    assert "sphere/report/report.html" in index and "wool/report/report.html" in index
    for name in ("sphere", "wool"):
        assert (out / name / "report" / "report.html").is_file() and (out / name / "render.exr").is_file()
    assert (out / "wool" / "bind.usda").is_file()

    first = {r["name"]: r for r in summary["entries"]}
    code, text, _ = run_cli(capsys, "approve", manifest, "--out", out, "--workers", "1", *confine)
    assert code == ExitCode.FAIL and "sphere: pass (unchanged)" in text and "wool: fail (unchanged): frame: " in text
    again = {r["name"]: r for r in json.loads((out / "summary.json").read_text())["entries"]}
    for name in ("sphere", "wool"):                  # a skipped entry keeps its metrics and reasons
        assert again[name]["flip_mean"] == first[name]["flip_mean"] and again[name]["reasons"] == first[name]["reasons"]
    assert first["wool"]["reasons"] and f"{first['wool']['flip_mean']:.4f}" in (out / "index.html").read_text()

    photo = tmp_path / "sphere_photo.exr"                         # a new plate: that entry runs again
    photo.write_bytes((out / "wool" / "render.exr").read_bytes())
    code, text, _ = run_cli(capsys, "approve", manifest, "--out", out, "--workers", "1", *confine)
    assert "sphere: fail (rendered)" in text and "wool: fail (unchanged)" in text


@pytest.mark.parametrize("body, message", [
    ("", "no [[entry]] tables"),
    ('[[entry]]\nname = "a"\n', "photo is missing"),
    ('[[entry]]\nname = "a"\nphoto = "p.exr"\nscene = "s.usda"\n', "s.usda not found"),
    ('[[entry]]\nname = "a"\nphoto = "m.toml"\nscene = "m.toml"\ncolour = 1\n', "unknown key(s) ['colour']"),
    ('[[entry]]\nname = "a"\nphoto = "m.toml"\nmaterial = "m.toml"\n', "material needs shot and prims"),
])
def test_bad_manifests_exit_3(capsys, tmp_path, body, message):
    manifest = tmp_path / "m.toml"
    manifest.write_text(body)
    code, _, err = run_cli(capsys, "approve", manifest, "--out", tmp_path / "out")
    assert code == EXIT_BAD_INPUT and message in err and len(err.strip().splitlines()) == 1
