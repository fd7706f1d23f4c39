"""Every figure kind renders a real picture; bad requests give one clear error."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_USAGE, main
from usd_brdf.device.plan import parse_plan
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.models import get_model
from usd_brdf.raw import write_raw_npz
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import plan_text

PLAN = plan_text([(45, 0, range(0, 360, 45))], step=5.0, stop=85.0)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("viz")
    raw, _ = simulate_raw("silk_lining", parse_plan(PLAN, d / "p.toml").points, defects=Defects(outlier_rate=0.02))
    write_raw_npz(raw, d / "raw.npz")
    write_table(BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoing", (6, 8, 24, 48)), d / "t.exr")
    return d


def picture_stats(path):
    buf = oiio.ImageBuf(str(path))
    px = buf.get_pixels(oiio.FLOAT)
    assert px is not None and not buf.has_error
    return px.shape, float(px[..., :3].std()), len(np.unique((px[..., :3] * 255).astype(np.uint8).reshape(-1, 3),
                                                               axis=0))


@pytest.mark.parametrize("kind, src, extra", [
    ("runs", "raw.npz", []), ("coverage", "raw.npz", []), ("polar", "raw.npz", []), ("polar", "t.exr", []),
    ("lobe", "t.exr", ["--linear"]), ("lobe", "raw.npz", []), ("compare", "raw.npz", ["--table", "t.exr"]),
    ("compare", "t.exr", ["--incident", "52,20"]), ("runs", "raw.npz", ["--table", "t.exr", "--channel", "G"]),
])
def test_every_kind_draws_a_real_figure(kind, src, extra, files, capsys):
    out = files / f"{kind}-{src}-{len(extra)}.png"
    extra = [str(files / x) if x.endswith(".exr") else x for x in extra]
    argv = ["plot", str(files / src), "--kind", kind, "--incident", "45,0", "--out", str(out), *extra]
    if "--incident" in extra:
        argv = ["plot", str(files / src), "--kind", kind, "--out", str(out), *extra]
    assert main(argv) == EXIT_OK
    shape, spread, colours = picture_stats(out)
    assert shape[0] > 300 and shape[1] > 400
    assert spread > 0.05 and colours > 50  # not a blank canvas


@pytest.mark.parametrize("argv, code, message", [
    (["--kind", "runs", "--incident", "10,0"], EXIT_BAD_INPUT, "no measured incident direction within 3.0 deg"),
    (["--kind", "compare"], EXIT_BAD_INPUT, "needs a table"),
    (["--kind", "polar", "--incident", "45,0", "--channel", "X"], EXIT_BAD_INPUT, "channel 'X' not in"),
    (["--kind", "sketch"], EXIT_USAGE, "invalid choice"),
])
def test_bad_plot_requests(argv, code, message, files, capsys):
    try:
        got = main(["plot", str(files / "raw.npz"), "--out", str(files / "bad.png"), *argv])
    except SystemExit as e:
        got = e.code
    assert got == code and message in capsys.readouterr().err
    assert not (files / "bad.png").exists()


def test_runs_needs_raw_samples(files, capsys):
    assert main(["plot", str(files / "t.exr"), "--kind", "runs", "--out", str(files / "x.png")]) == EXIT_BAD_INPUT
    assert "needs raw samples" in capsys.readouterr().err
