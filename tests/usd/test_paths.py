"""Asset containment: paths that escape the asset root are refused by publish, bind, usdz
packaging and validate (``..``, absolute paths, ``file:`` URLs, symlinks pointing out)."""

from __future__ import annotations

import os

import pytest

from usd_brdf.cli import ExitCode, EXIT_BAD_INPUT, EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from usd_brdf.usd import UsdError, register
from usd_brdf.usd.paths import escapes
from usd_brdf.usd.publish import package
from usd_brdf.usd.store import file_digest
from tests.conftest import run_cli

run = run_cli

LAYER = """#usda 1.0
(
    defaultPrim = "m"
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
)
def Xform "Shot"
{
    def Mesh "Cloth"
    {
    }
}
"""


def _table(path):
    write_table(BrdfTable.from_model(get_model("cotton_shirt"), "incidentOutgoingIsotropic", (4, 8, 8)), path)
    return path


@pytest.fixture
def outside(tmp_path):
    """A table outside the asset root, and the root folder itself."""
    _table(tmp_path / "outside.exr")
    root = tmp_path / "asset"
    root.mkdir()
    _table(root / "inside.exr")
    return root


ESCAPES = {
    "dotdot": ("../outside.exr", "climbs out of the asset root"),
    "absolute": (None, "is absolute"),                   # filled with the absolute path of outside.exr
    "url": ("file:///etc/hostname", "is a URL"),
    "symlink": ("./link.exr", "(symlinks followed), outside the asset root"),
}


def _escaping_layer(root, kind):
    authored, message = ESCAPES[kind]
    if kind == "absolute":
        authored = str(root.parent / "outside.exr")
    if kind == "symlink":
        os.symlink(root.parent / "outside.exr", root / "link.exr")
    layer = root / "m.usda"
    layer.write_text(LAYER.format(table=authored))
    return layer, message


def test_a_self_contained_layer_has_no_escapes(outside):
    register()
    layer = outside / "m.usda"
    layer.write_text(LAYER.format(table="./inside.exr"))
    assert escapes(layer) == []


@pytest.mark.parametrize("kind", sorted(ESCAPES))
def test_escapes_names_the_layer_the_path_and_the_problem(outside, kind):
    register()
    layer, message = _escaping_layer(outside, kind)
    found = escapes(layer)
    assert len(found) == 1 and message in found[0] and str(layer) in found[0]


def test_escapes_follow_sublayers_and_references(outside):
    register()
    (outside / "sub").mkdir()
    (outside / "sub" / "inner.usda").write_text(LAYER.format(table="../../outside.exr"))
    (outside / "m.usda").write_text('#usda 1.0\n(\n    subLayers = [@./sub/inner.usda@]\n)\n')
    found = escapes(outside / "m.usda")
    assert len(found) == 1 and "inner.usda: @../../outside.exr@ climbs out" in found[0]


@pytest.mark.parametrize("kind", sorted(ESCAPES))
def test_usdz_packaging_refuses_a_layer_whose_paths_escape(outside, kind):
    register()
    layer, message = _escaping_layer(outside, kind)
    with pytest.raises(UsdError, match="outside the asset root|climbs out|is absolute|is a URL"):
        package(layer, outside / "m.usdz")
    assert not (outside / "m.usdz").exists()
    assert [p.name for p in outside.iterdir() if p.suffix == ".usdz"] == []


def test_usdz_packaging_of_a_contained_layer_works(outside):
    register()
    (outside / "m.usda").write_text(LAYER.format(table="./inside.exr"))
    package(outside / "m.usda", outside / "m.usdz")
    assert (outside / "m.usdz").stat().st_size > (outside / "inside.exr").stat().st_size


@pytest.mark.parametrize("kind", sorted(ESCAPES))
def test_bind_refuses_a_material_whose_paths_escape(capsys, tmp_path, outside, kind):
    layer, message = _escaping_layer(outside, kind)
    (tmp_path / "shot.usda").write_text(SHOT)
    out = tmp_path / "bind.usda"
    code, _, err = run(capsys, "bind", "--shot", tmp_path / "shot.usda", "--material", layer,
                       "--prim", "/Shot/Cloth", "--out", out)
    assert code == EXIT_BAD_INPUT and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bind_refuses_a_material_given_as_a_url(capsys, tmp_path):
    (tmp_path / "shot.usda").write_text(SHOT)
    code, _, err = run(capsys, "bind", "--shot", tmp_path / "shot.usda", "--material", "file:///etc/m.usda",
                       "--prim", "/Shot/Cloth", "--out", tmp_path / "bind.usda")
    assert code == EXIT_BAD_INPUT and "found a URL" in err


@pytest.mark.parametrize("kind", sorted(ESCAPES))
def test_validate_reports_asset_paths_that_escape(capsys, outside, kind):
    layer, message = _escaping_layer(outside, kind)
    code, out, _ = run(capsys, "validate", layer)
    assert code == ExitCode.FAIL
    lines = [ln for ln in out.splitlines() if "asset-inside-root" in ln]
    assert len(lines) == 1 and lines[0].startswith("error: /m: asset-inside-root: ") and message in lines[0]


def test_publish_copies_a_symlinked_table_in_and_never_writes_through_planted_links(capsys, tmp_path, outside):
    """The source may be a link (its content is copied); links planted in the asset folder,
    the root layer or a version folder pointing outside, are replaced, never written through."""
    os.symlink(outside / "inside.exr", tmp_path / "linked table.exr")
    victim_dir = tmp_path / "victim"
    victim_dir.mkdir()
    (victim_dir / "keep.txt").write_text("untouched")
    (tmp_path / "victim.usda").write_text("untouched")
    root = tmp_path / "assets" / "cotton"
    root.mkdir(parents=True)
    os.symlink(tmp_path / "victim.usda", root / "cotton.usda")
    os.symlink(victim_dir, root / "v001")
    os.symlink(victim_dir, root / "tables")
    os.symlink(victim_dir, root / "shaders")
    code, _, err = run(capsys, "publish", tmp_path / "linked table.exr", "--name", "cotton", "--out",
                       tmp_path / "assets", "--version", "1", "--force", "--usdz")
    assert code == EXIT_OK, err
    assert (tmp_path / "victim.usda").read_text() == "untouched"
    assert sorted(p.name for p in victim_dir.iterdir()) == ["keep.txt"]
    assert not any((root / n).is_symlink() for n in ("cotton.usda", "v001", "tables", "shaders"))
    copied = root / "tables" / f"{file_digest(outside / 'inside.exr')[:16]}.exr"     # named by its content
    assert copied.is_file() and not copied.is_symlink()
    assert copied.read_bytes() == (outside / "inside.exr").read_bytes()
    assert escapes(root / "cotton.usda") == []
    assert run(capsys, "validate", root / "cotton.usda")[0] == EXIT_OK
    assert run(capsys, "validate", root / "cotton.usdz")[0] == EXIT_OK
