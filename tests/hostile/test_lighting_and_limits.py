"""Hostile inputs to probe merge and unwrap, and the size limits every reader's option raises.

A bracket's exposure times must be a camera's (1e-7 s to a day, finite, distinct), from a
regular file; the same image may not be given twice; nothing non-finite or negative is
written. Each limit refuses a file beyond it before reading, and ``--max-*`` lets it in.
"""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.imageio import write_image
from usd_brdf.lighting.files import BallView, merge_bracket_file, unwrap_probe_file
from usd_brdf.raw import write_raw_npz
from usd_brdf.device.plan import parse_plan
from tests.conftest import REPO, plan_text
from tests.conftest import run_cli as run_in_process
from tests.hostile.util import SPECIAL, check_refused, refuse, special_file

SHIPPED_TABLE = REPO / "assets" / "tables" / "carpaint_red.mbsdf"


def _bracket(tmp_path, n=3):
    rng = np.random.default_rng(0)
    names = []
    for k in range(n):
        path = tmp_path / f"ball_{k}.png"
        write_image(path, (rng.uniform(0, 1, (16, 16, 3)) * 255).astype(np.uint8), oiio.UINT8)
        names.append(path)
    return names


@pytest.mark.parametrize("time", ["inf", "1e-320", "nan", "-0.5", "0", "1e9", "1/0"])
def test_exposure_times_outside_a_cameras_range_are_refused(tmp_path, time):
    names = _bracket(tmp_path)
    times = tmp_path / "times.txt"
    times.write_text(f"{names[0].name} {time}\n{names[1].name} 0.5\n{names[2].name} 0.25\n")
    refuse(lambda: merge_bracket_file(names, tmp_path / "out.exr", times=times), "times.txt", names[0].name)
    assert not (tmp_path / "out.exr").exists()


def test_the_same_image_twice_and_special_times_files_are_refused(tmp_path):
    names = _bracket(tmp_path, 2)
    refuse(lambda: merge_bracket_file([names[0], names[1], names[0]], tmp_path / "o.exr"), "ball_0.png", "twice")
    for k, kind in enumerate(SPECIAL):
        folder = tmp_path / f"s{k}"
        folder.mkdir()
        times = special_file(folder, kind, ".txt")
        refuse(lambda: merge_bracket_file(names, tmp_path / "o.exr", times=times), str(times))


def test_a_non_finite_ball_image_writes_nothing(tmp_path):
    ball = tmp_path / "ball.exr"
    pixels = np.ones((32, 32, 3), np.float32)
    pixels[3, 4] = np.inf
    write_image(ball, pixels, oiio.FLOAT, ("R", "G", "B"))
    refuse(lambda: unwrap_probe_file([BallView(str(ball), (16.0, 16.0), 15.0)], tmp_path / "p.exr", width=64),
           "ball.exr", "non-finite")
    refuse(lambda: unwrap_probe_file([BallView(str(ball), (16.0, 16.0), 15.0)], tmp_path / "p.exr", width=7),
           "--width")
    assert not (tmp_path / "p.exr").exists()


def test_limits_refuse_before_reading_and_the_options_raise_them(tmp_path, capsys):
    plan = parse_plan(plan_text([(30, 0, [0, 90, 180, 270])], step=10.0), tmp_path / "p.toml")
    raw, _ = simulate_raw("lambert", plan.points, defects=Defects(outlier_rate=0.0))
    npz = tmp_path / "raw.npz"
    write_raw_npz(raw, npz)
    line = check_refused(tmp_path, ["raw", "info", npz, "--max-samples", "10"], "raw.npz")
    assert "10" in line
    code, out, _ = run_in_process(capsys, "raw", "info", npz, "--max-samples", str(len(raw)))
    assert code == 0 and str(len(raw)) in out
    check_refused(tmp_path, ["table", "info", SHIPPED_TABLE, "--max-values", "100"], SHIPPED_TABLE.name)
    png = _bracket(tmp_path, 1)[0]
    check_refused(tmp_path, ["probe", "unwrap", png, "--out", tmp_path / "p.exr", "--max-pixels", "100"], "ball_0.png")

