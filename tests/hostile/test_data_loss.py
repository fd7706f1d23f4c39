"""No command loses an input: outputs that are inputs, foreign folders, planted symlinks,
and kills at every file-system step of the multi-file writers (publish, clean, compare)."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.atomic import MARKER
from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import REPO, run_cli

LIN = "Linear Rec.709 (sRGB)"

# A child process that runs one usd-brdf command and dies (os._exit, as kill -9 would:
# no cleanup runs) just before its KILL_AT-th file-system step inside ROOT.
KILL_HARNESS = r"""
import os, sys
import usd_brdf.atomic as atomic
root, kill_at = sys.argv[1], int(sys.argv[2])
count = 0
def step(fn):
    def wrapped(*args, **kwargs):
        global count
        if any(isinstance(a, (str, bytes, os.PathLike)) and os.fsdecode(a).startswith(root) for a in args) \
                or fn.__name__ in ("fsync", "_exchange"):
            count += 1
            if count == kill_at:
                os._exit(137)
        return fn(*args, **kwargs)
    return wrapped
for name in ("rename", "replace", "unlink", "rmdir", "mkdir", "fsync"):
    setattr(os, name, step(getattr(os, name)))
atomic._exchange = step(atomic._exchange)
from usd_brdf.cli import main
code = main(sys.argv[3:])
print(f"steps: {count}", file=sys.stderr)
sys.exit(code)
"""


def run_killed(root: Path, kill_at: int, *argv) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-c", KILL_HARNESS, str(root), str(kill_at), *map(str, argv)],
                          capture_output=True, text=True, env=env, cwd=root, timeout=120)


def kill_campaign(root: Path, argv: list, check) -> int:
    """Run ``argv`` killed before each of its steps in turn, then once to the end; ``check()``
    after every run must find the outputs consistent. Returns the number of steps."""
    k = 1
    while True:
        proc = run_killed(root, k, *argv)
        check(killed=proc.returncode == 137)
        if proc.returncode != 137:
            assert proc.returncode == EXIT_OK, proc.stderr
            return k - 1
        k += 1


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
    assert run_killed(tmp_path, 10**6, *argv).returncode == EXIT_OK
    whole = set(tree(review))
    (review / "report.json").write_text('{"old": true}')     # tell the old report from the new one

    def check(killed):
        assert set(tree(review)) == whole                       # the old report or the new one, whole
        assert digest(cg) and digest(photo)

    steps = kill_campaign(tmp_path, argv, check)
    assert steps >= 5 and '"old"' not in (review / "report.json").read_text()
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
    steps = kill_campaign(tmp_path, argv, check)
    assert steps >= 5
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
    assert run_killed(tmp_path, 10**6, *argv, "--no-auto").returncode == EXIT_OK
    old = (digest(out), digest(edits))

    def check(killed):
        pair = (digest(out), digest(edits))
        try:
            read_raw_npz(out)
        except RawError as e:       # the commit record is there: the next clean rolls it forward
            assert "interrupted" in str(e)
            assert run_killed(tmp_path, 10**6, "raw", "info", out).returncode == EXIT_BAD_INPUT
            return
        assert pair == old or (pair[0] != old[0] and pair[1] != old[1])     # both new or both old

    steps = kill_campaign(tmp_path, argv, check)
    assert steps >= 5 and digest(edits) != old[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clean.edits.json", "clean.npz", "raw.npz"]


def test_an_interrupted_clean_is_finished_by_the_next(raw_file, tmp_path):
    from usd_brdf.atomic import commit_record

    out = tmp_path / "clean.npz"
    argv = ["clean", raw_file, "--out", out, "--author", "a"]
    k = 1
    while not commit_record(out).exists():           # the first kill that leaves the record
        assert run_killed(tmp_path, k, *argv).returncode == 137
        k += 1
    assert run_killed(tmp_path, 10**6, *argv).returncode == EXIT_OK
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
