"""No command loses an input: outputs that are inputs, foreign folders, planted symlinks,
and kills at every file-system step of the multi-file writers (publish, clean, compare)."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.atomic import MARKER
from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import REPO, run_cli
from tests.hostile.killer import KILLED, Killer

LIN = "Linear Rec.709 (sRGB)"

#: publish's fits: pure functions of the table, computed before its first file-system step.
FITS = ("usd_brdf.models.preview:fit_preview", "usd_brdf.models.openpbr_fit:fit_openpbr")


def _kind(step: str) -> str:
    """A step with the writer's process id and random suffixes taken out (``.x.tmp-123-ab12`` ->
    ``.x.tmp-*``, a temporary folder -> ``$TMPDIR/*``), so one writer's steps compare with another run's."""
    step = re.sub(r"\S*-killer/tmp/[^/ ]+", "$TMPDIR/*", step)        # a mkdtemp folder outside root
    return re.sub(r"\.(tmp|staging|old)-\d+-[^/ ]*", r".\1-*", step)


def kill_at_every_step(killer: Killer, argv: list, check, fresh) -> list[str]:
    """Kill ``argv`` before every one of its file-system steps; ``check(killed=)`` after every run.

    First a traced run records the writer's steps from the starting state (``fresh()`` restores it),
    then :meth:`Killer.campaign` kills run k before its k-th step, each run starting from what the
    last one left (so leftovers on leftovers are swept too). Those leftovers change the later runs'
    step sequences (a run that rolls a commit forward), so some steps of the writer may never be the
    k-th: each such step is then killed from the starting state and the run after it must finish the
    job. Returns the steps the kills fell before; every step of the traced run is among them."""
    traced = killer.run(10**6, *argv, trace=True)
    assert traced.returncode == EXIT_OK and traced.steps, traced.stderr
    fresh()
    reached = killer.campaign(argv, check)
    for k, step in enumerate(traced.steps, start=1):
        if _kind(step) in {_kind(s) for s in reached}:
            continue
        fresh()
        run = killer.run(k, *argv)
        assert run.returncode == KILLED and _kind(run.killed_at) == _kind(step), run.stderr
        check(killed=True)
        reached.append(run.killed_at)
        run = killer.run(10**6, *argv)
        check(killed=False)
        assert run.returncode == EXIT_OK, run.stderr
    assert {_kind(s) for s in traced.steps} <= {_kind(s) for s in reached}
    assert len(reached) >= len(traced.steps)
    return reached


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def tree(path: Path) -> dict[str, str]:
    return {str(p.relative_to(path)): digest(p) for p in sorted(path.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def table_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("t") / "cotton.exr"
    write_table(BrdfTable.from_model(get_model("cotton_shirt"), "incidentOutgoingIsotropic", (8, 16, 16)), path)
    return path


def _exr(path, pixels):
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.FLOAT)
    spec.attribute("usdBrdf:colorSpace", LIN)
    buf = oiio.ImageBuf(spec)
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels, np.float32))
    assert buf.write(str(path))
    return path


@pytest.fixture
def images(tmp_path):
    rng = np.random.default_rng(3)
    pixels = rng.uniform(0.1, 0.9, (24, 32, 3)).astype(np.float32)
    return _exr(tmp_path / "cg.exr", pixels), _exr(tmp_path / "photo.exr", pixels * 1.01)


# --- compare --out ---------------------------------------------------------------------


def test_compare_never_replaces_the_folder_holding_its_inputs(capsys, images, tmp_path):
    cg, photo = images
    before = tree(tmp_path)
    code, _, err = run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", tmp_path)
    assert code == EXIT_BAD_INPUT and err.count("\n") == 1 and str(tmp_path) in err
    assert tree(tmp_path) == before


def test_compare_never_replaces_a_file_or_a_foreign_folder(capsys, images, tmp_path):
    cg, photo = images
    plate = tmp_path / "plate.jpg"
    plate.write_bytes(b"a photograph")
    code, _, err = run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", plate)
    assert code == EXIT_BAD_INPUT and "not a folder" in err and plate.read_bytes() == b"a photograph"
    mine = tmp_path / "notes"
    mine.mkdir()
    (mine / "todo.txt").write_text("keep me")
    code, _, err = run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", mine)
    assert code == EXIT_BAD_INPUT and "did not write" in err and (mine / "todo.txt").read_text() == "keep me"
    link = tmp_path / "link"
    link.symlink_to(mine)
    code, _, err = run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", link)
    assert code == EXIT_BAD_INPUT and "symlink" in err and sorted(os.listdir(mine)) == ["todo.txt"]


def test_compare_replaces_its_own_earlier_report_and_an_empty_folder(capsys, images, tmp_path):
    cg, photo = images
    review = tmp_path / "review"
    review.mkdir()
    assert run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", review)[0] == EXIT_OK
    assert (review / MARKER).exists()
    assert run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", review)[0] == EXIT_OK
    (review / MARKER).unlink()          # a report written before folders carried the marker
    assert run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", review)[0] == EXIT_OK
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cg.exr", "photo.exr", "review"]


def test_a_report_folder_is_always_whole_after_a_kill_at_any_step(images, tmp_path):
    cg, photo = images
    review = tmp_path / "review"
    argv = ["compare", "--cg", cg, "--photo", photo, "--out", review]
    with Killer(tmp_path) as killer:
        assert killer.run(10**6, *argv).returncode == EXIT_OK
        whole = set(tree(review))

        def mark_old():                                          # tell the old report from the new one
            (review / "report.json").write_text('{"old": true}')

        def check(killed):
            assert set(tree(review)) == whole                   # the old report or the new one, whole
            assert digest(cg) and digest(photo)

        mark_old()
        steps = kill_at_every_step(killer, argv, check, fresh=mark_old)
    assert len(steps) >= 5 and '"old"' not in (review / "report.json").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cg.exr", "photo.exr", "review"]   # nothing stale


# --- bind --out ------------------------------------------------------------------------


@pytest.fixture
def shot_and_material(capsys, tmp_path, table_file):
    shot = tmp_path / "shot"
    shutil.copytree(REPO / "assets" / "shot", shot)
    assert run_cli(capsys, "publish", table_file, "--name", "cotton", "--out", tmp_path / "assets")[0] == EXIT_OK
    return shot, tmp_path / "assets" / "cotton"


@pytest.mark.parametrize("target", ["shot.usda", "geo.usda", "cotton.usda", "v001/cotton.usda"])
def test_bind_refuses_to_write_any_layer_of_the_shot_or_the_material(capsys, shot_and_material, target):
    shot, material = shot_and_material
    out = (shot if target.endswith(("shot.usda", "geo.usda")) else material) / target
    before = {p: digest(p) for p in [*shot.glob("*.usda"), *material.rglob("*.usda")]}
    code, _, err = run_cli(capsys, "bind", "--shot", shot / "shot.usda", "--material", material / "cotton.usda",
                           "--prim", "/Shot/Geo/Cloth", "--out", out)
    assert code == EXIT_BAD_INPUT and err.count("\n") == 1
    assert "is a layer of the" in err or "is an input of this command" in err
    assert {p: digest(p) for p in before} == before


def test_bind_refuses_a_link_to_a_shot_layer(capsys, shot_and_material, tmp_path):
    shot, material = shot_and_material
    link = tmp_path / "override.usda"
    link.symlink_to(shot / "geo.usda")
    before = digest(shot / "geo.usda")
    code, _, err = run_cli(capsys, "bind", "--shot", shot / "shot.usda", "--material", material / "cotton.usda",
                           "--prim", "/Shot/Geo/Cloth", "--out", link)
    assert code == EXIT_BAD_INPUT and digest(shot / "geo.usda") == before


# --- publish ---------------------------------------------------------------------------


def test_publish_never_writes_through_a_symlinked_asset_folder(capsys, table_file, tmp_path):
    victim = tmp_path / "elsewhere"
    victim.mkdir()
    out = tmp_path / "assets"
    out.mkdir()
    (out / "cotton").symlink_to(victim)
    code, _, err = run_cli(capsys, "publish", table_file, "--name", "cotton", "--out", out)
    assert code == EXIT_BAD_INPUT and "symlink" in err
    assert list(victim.iterdir()) == []


def test_publish_force_is_consistent_after_a_kill_at_any_step(capsys, table_file, tmp_path):
    from pxr import Usd

    out = tmp_path / "assets"
    assert run_cli(capsys, "publish", table_file, "--name", "cotton", "--out", out)[0] == EXIT_OK
    root = out / "cotton"

    def check(killed):
        stage = Usd.Stage.Open(str(root / "cotton.usda"))
        assert not stage.GetCompositionErrors(), stage.GetCompositionErrors()
        table = stage.GetDefaultPrim().GetAttribute("inputs:usdBrdf:table").Get()
        assert table.resolvedPath and Path(table.resolvedPath).is_file()
        assert (root / "v001" / "cotton.usda").is_file()

    argv = ["publish", table_file, "--name", "cotton", "--out", out, "--version", "1", "--force"]
    with Killer(tmp_path, memo=FITS) as killer:
        steps = kill_at_every_step(killer, argv, check, fresh=lambda: None)
    assert len(steps) >= 5
    assert sorted(p.name for p in root.iterdir()) == ["cotton.usda", "shaders", "tables", "v001"]   # nothing stale
    assert not [p for p in (root / "tables").iterdir() if p.name.startswith(".")]


def test_the_two_rename_fallback_is_undone_on_the_next_run(tmp_path):
    """Where renameat2 is missing, a kill between the two renames leaves the old folder
    under its hidden name; the next writer puts it back before it builds its own."""
    from usd_brdf import atomic

    final = tmp_path / "v001"
    final.mkdir()
    (final / "a.txt").write_text("old")
    trash = tmp_path / ".v001.old-999999999-x"      # what a killed writer (a dead pid) leaves
    os.rename(final, trash)
    staging = atomic.staging_dir(final)
    assert (final / "a.txt").read_text() == "old" and not trash.exists()
    (staging / "a.txt").write_text("new")
    with atomic._no_libc():
        atomic.replace_dir(staging, final)
    assert (final / "a.txt").read_text() == "new" and sorted(os.listdir(tmp_path)) == ["v001"]


# --- clean -----------------------------------------------------------------------------


@pytest.fixture
def raw_file(tmp_path):
    from usd_brdf.raw import RawSamples, write_raw_npz

    rng = np.random.default_rng(5)
    n = 300
    angles = dict(theta_i=np.full(n, 0.5), phi_i=np.zeros(n), theta_o=rng.uniform(0.05, 1.4, n),
                  phi_o=rng.uniform(0, 2 * np.pi, n))
    values = rng.uniform(0.1, 0.3, (n, 3))
    samples = RawSamples(**angles, values=values, channels=("R", "G", "B"), color_space=LIN)
    path = tmp_path / "raw.npz"
    write_raw_npz(samples, path)
    return path


def test_clean_never_overwrites_its_input_or_its_edit_list(capsys, raw_file, tmp_path):
    before = digest(raw_file)
    code, _, err = run_cli(capsys, "clean", raw_file, "--out", raw_file)
    assert code == EXIT_BAD_INPUT and "is an input" in err and digest(raw_file) == before
    edits = tmp_path / "clean.edits.json"
    edits.write_text('{"formatVersion": 1, "operations": []}')
    code, _, err = run_cli(capsys, "clean", raw_file, "--edits", edits, "--out", tmp_path / "clean.npz")
    assert code == EXIT_BAD_INPUT and "edit list" in err and not (tmp_path / "clean.npz").exists()


@pytest.mark.parametrize("argv", [
    ["table", "convert", "IN.exr", "IN.exr"],
    ["raw", "export", "raw.npz", "--out", "raw.npz"],
    ["resample", "raw.npz", "--grid", "theta_i=0:10:10,theta_o=0:80:10,phi_d=0:180:30", "--out", "raw.npz"],
])
def test_no_command_writes_over_its_input(capsys, raw_file, table_file, tmp_path, argv):
    shutil.copy(table_file, tmp_path / "IN.exr")
    argv = [str(tmp_path / a) if a in ("IN.exr", "raw.npz") else a for a in argv]
    before = tree(tmp_path)
    code, _, err = run_cli(capsys, *argv)
    assert code == EXIT_BAD_INPUT and "is an input of this command" in err
    assert tree(tmp_path) == before


def test_clean_outputs_are_consistent_after_a_kill_at_any_step(raw_file, tmp_path):
    from usd_brdf.raw import read_raw_npz
    from usd_brdf.raw.samples import RawError

    out, edits = tmp_path / "clean.npz", tmp_path / "clean.edits.json"
    argv = ["clean", raw_file, "--out", out, "--author", "a"]
    with Killer(tmp_path) as killer:
        assert killer.run(10**6, *argv, "--no-auto").returncode == EXIT_OK
        old = (digest(out), digest(edits))
        old_bytes = (out.read_bytes(), edits.read_bytes())

        def restore_old():
            out.write_bytes(old_bytes[0])
            edits.write_bytes(old_bytes[1])

        def check(killed):
            pair = (digest(out), digest(edits))
            try:
                read_raw_npz(out)
            except RawError as e:       # the commit record is there: the next clean rolls it forward
                assert "interrupted" in str(e)
                assert killer.run(10**6, "raw", "info", out).returncode == EXIT_BAD_INPUT
                return
            assert pair == old or (pair[0] != old[0] and pair[1] != old[1])     # both new or both old

        steps = kill_at_every_step(killer, argv, check, fresh=restore_old)
    assert len(steps) >= 5 and digest(edits) != old[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clean.edits.json", "clean.npz", "raw.npz"]


def test_an_interrupted_clean_is_finished_by_the_next(raw_file, tmp_path):
    from usd_brdf.atomic import commit_record

    out = tmp_path / "clean.npz"
    argv = ["clean", raw_file, "--out", out, "--author", "a"]
    with Killer(tmp_path) as killer:
        k = 1
        while not commit_record(out).exists():           # the first kill that leaves the record
            assert killer.run(k, *argv).returncode == KILLED
            k += 1
        assert killer.run(10**6, *argv).returncode == EXIT_OK
    assert not commit_record(out).exists()


# --- modes -----------------------------------------------------------------------------


def test_output_folders_and_files_follow_the_umask(capsys, images, table_file, tmp_path):
    cg, photo = images
    old = os.umask(0o022)
    try:
        assert run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", tmp_path / "review")[0] == EXIT_OK
        assert run_cli(capsys, "publish", table_file, "--name", "cotton", "--out", tmp_path / "a")[0] == EXIT_OK
    finally:
        os.umask(old)
    for folder in (tmp_path / "review", tmp_path / "a" / "cotton" / "v001", tmp_path / "a" / "cotton" / "tables"):
        assert folder.stat().st_mode & 0o777 == 0o755, folder
    for file in (tmp_path / "review" / "report.html", tmp_path / "a" / "cotton" / "v001" / "cotton.usda",
                 next((tmp_path / "a" / "cotton" / "tables").iterdir())):
        assert file.stat().st_mode & 0o777 == 0o644, file


# --- demo ------------------------------------------------------------------------------


def test_the_demo_never_replaces_a_foreign_folder_or_its_assets(tmp_path):
    from usd_brdf.demo.pipeline import run_demo
    from usd_brdf.outputs import OutputError

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep")
    with pytest.raises(OutputError, match="did not write"):
        run_demo(mine, quick=True, echo=lambda *a: None)
    assets = tmp_path / "assets"
    shutil.copytree(REPO / "assets", assets)
    (assets / MARKER).write_text("")
    with pytest.raises(OutputError, match="holds an input"):
        run_demo(assets, quick=True, assets=assets, echo=lambda *a: None)
    assert (mine / "thesis.tex").read_text() == "keep" and (assets / "shot" / "shot.usda").is_file()
