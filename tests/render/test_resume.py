"""Interrupted and resumed renders, as a user runs them: ``usd-brdf render`` in a real
subprocess, SIGINT or SIGTERM sent mid-render, then the printed ``--resume`` command.

The partial EXR is a valid image whose header records the samples done; the resumed
image is bit-identical to an uninterrupted render of the same seed (threads or Dask);
a resume of another scene or other settings is refused in one line (exit 3).
"""

from __future__ import annotations

import json
import queue
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_INTERRUPTED, main
from usd_brdf.render.progressive import ResumeError, partial_header, state_files
from usd_brdf.render.render import render_file
from usd_brdf.render.tracer import RenderSettings
from tests.conftest import real_file
from tests.render import scenes

W, H, SPP, SEED = 64, 48, 32, 5
CLI = [sys.executable, "-m", "usd_brdf.cli"]


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    return scenes.sphere_in_dome(tmp_path_factory.mktemp("resume") / "scene.usda", probe=real_file("hdri", "city.exr"))


@pytest.fixture(scope="module")
def reference(scene) -> np.ndarray:
    """The uninterrupted render (one thread: the image does not depend on the thread count)."""
    return render_file(scene, RenderSettings(W, H, SPP, SEED, 8, threads=1)).image


def _read(path: Path) -> tuple[np.ndarray, dict]:
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    spec = buf.spec()
    meta = {a.name: a.value for a in spec.extra_attribs if a.name.startswith("usdBrdf:")}
    return buf.get_pixels(oiio.FLOAT)[:, :, :3], meta


def _interrupt(scene: Path, out: Path, signum: int, after_paths: int, *extra: str):
    """Run the render, send ``signum`` once its progress lines show ``after_paths`` paths done."""
    cmd = CLI + ["render", str(scene), "--out", str(out), "--res", str(W), str(H), "--spp", str(SPP),
                 "--seed", str(SEED), "--threads", "2", "--progress-every", "0", *extra]
    proc = subprocess.Popen(cmd, cwd=out.parent, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stderr], daemon=True).start()
    err, deadline, sent = [], time.monotonic() + 300, False
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.1)
        except queue.Empty:
            continue
        err.append(line)
        m = re.match(r"render: ([\d,]+)/([\d,]+) paths", line)
        if m and not sent and int(m.group(1).replace(",", "")) >= after_paths:
            proc.send_signal(signum)
            sent = True
    out_text = proc.stdout.read()
    proc.wait(timeout=120)
    time.sleep(0.2)
    while not lines.empty():
        err.append(lines.get())
    assert sent, f"the render ended before it was interrupted: {''.join(err)}"
    return proc.returncode, out_text, "".join(err)


def test_sigint_writes_a_partial_exr_and_resume_is_bit_identical(scene, reference, tmp_path):
    out = tmp_path / "beauty.exr"
    chunk = W * H * 4
    code, stdout, stderr = _interrupt(scene, out, signal.SIGINT, 2 * chunk)
    assert code == EXIT_INTERRUPTED, stderr
    assert "Traceback" not in stderr
    assert re.search(r"render: [\d,]+/[\d,]+ paths \(\d+%\)", stderr)      # progress lines without a terminal
    assert "interrupted: wrote the partial render" in stdout
    image, meta = _read(out)
    record = json.loads(meta["usdBrdf:partial"])
    done = int(meta["usdBrdf:spp"])
    assert 8 <= done < SPP and done % 4 == 0 and record["spp_done"] == done and record["spp_target"] == SPP
    assert image.shape == (H, W, 3) and np.all(np.isfinite(image)) and image.mean() > 0
    # The partial image is a noisier estimate of the same picture.
    assert abs(image.mean() - reference.mean()) < 0.1 * reference.mean()
    assert [p.name for p in state_files(out)] == [record["state"]]
    hint = next(line for line in stderr.splitlines() if "resume with:" in line).split("resume with: ", 1)[1]
    argv = shlex.split(hint)
    assert argv[0] == "usd-brdf" and argv[-1] == "--resume"
    done_proc = subprocess.run(CLI + argv[1:], cwd=out.parent, capture_output=True, text=True, timeout=300)
    assert done_proc.returncode == 0, done_proc.stderr
    final, meta = _read(out)
    assert "usdBrdf:partial" not in meta and int(meta["usdBrdf:spp"]) == SPP
    assert np.array_equal(final, reference)
    assert state_files(out) == []
    assert partial_header(out) is None


def test_sigterm_then_resume_on_two_dask_workers_is_bit_identical(scene, reference, tmp_path):
    from usd_brdf.render.files import render_to_file

    out = tmp_path / "beauty.exr"
    code, stdout, stderr = _interrupt(scene, out, signal.SIGTERM, W * H * 4)
    assert code == EXIT_INTERRUPTED and "resume with:" in stderr, stderr
    done = int(_read(out)[1]["usdBrdf:spp"])
    assert 4 <= done < SPP
    result = render_to_file(scene, out, RenderSettings(W, H, SPP, SEED, 8, threads=2), resume=True, workers=2)
    assert not result.partial and result.paths == W * H * (SPP - done)
    assert np.array_equal(_read(out)[0], reference)


@pytest.fixture
def partial(scene, tmp_path) -> Path:
    """A partial render stopped (in process) after its second chunk."""
    from usd_brdf.render.files import render_to_file

    stop = threading.Event()

    class Bar:
        def __init__(self, total, initial=0):
            self.n = initial

        def update(self, k):
            self.n += k
            if self.n >= 2 * W * H * 4:
                stop.set()

        def close(self):
            pass

    out = tmp_path / "partial.exr"
    result = render_to_file(scene, out, RenderSettings(W, H, SPP, SEED, 8, threads=1), progress_factory=Bar, stop=stop)
    assert result.partial and result.spp_done == 8
    return out


@pytest.mark.parametrize("change, why", [
    (["--seed", "6"], "settings.seed 5 != 6"),
    (["--spp", "16"], "settings.spp 32 != 16"),
    (["--max-depth", "4"], "settings.max_depth 8 != 4"),
    (["--working-space", "Linear Rec.709 (sRGB)"], "working_space"),
])
def test_resume_refuses_other_settings(scene, partial, capsys, change, why):
    args = ["render", str(scene), "--out", str(partial), "--res", str(W), str(H), "--spp", str(SPP),
            "--seed", str(SEED), "--resume"]
    for k in range(0, len(change), 2):
        i = args.index(change[k]) if change[k] in args else None
        if i is None:
            args += change[k:k + 2]
        else:
            args[i + 1] = change[k + 1]
    before = partial.read_bytes()
    assert main(args) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot resume" in err and why in err, err
    assert partial.read_bytes() == before and len(state_files(partial)) == 1    # nothing touched


def test_resume_refuses_a_changed_scene_or_a_damaged_state(scene, partial, capsys, tmp_path):
    from usd_brdf.render.files import render_to_file

    other = scenes.sphere_in_dome(tmp_path / "other.usda", probe=real_file("hdri", "city.exr"), intensity=1.01)
    with pytest.raises(ResumeError, match="the scene changed"):
        render_to_file(other, partial, RenderSettings(W, H, SPP, SEED, 8, threads=1), resume=True)
    state, = state_files(partial)
    data = bytearray(state.read_bytes())
    data[-10] ^= 0xFF
    state.write_bytes(bytes(data))
    assert main(["render", str(scene), "--out", str(partial), "--res", str(W), str(H), "--spp", str(SPP),
                 "--seed", str(SEED), "--resume"]) == EXIT_BAD_INPUT
    assert "sha256 differs" in capsys.readouterr().err


def test_resume_refuses_a_state_of_another_dome_sampler(scene, partial, monkeypatch):
    """A partial render's samples are not continued by another dome sampler (the alias table
    of states saved before issue 20's CDF inversion): the images would match neither build."""
    from usd_brdf.render import environment
    from usd_brdf.render.files import render_to_file

    monkeypatch.setattr(environment, "DOME_SAMPLING", "alias")
    with pytest.raises(ResumeError, match="dome_sampling 'cdf-inversion' != 'alias' asked"):
        render_to_file(scene, partial, RenderSettings(W, H, SPP, SEED, 8, threads=1), resume=True)


def test_resume_of_a_finished_render_is_refused(scene, tmp_path, capsys):
    out = tmp_path / "done.exr"
    args = ["render", str(scene), "--out", str(out), "--res", "8", "6", "--spp", "4", "--seed", "1"]
    assert main(args) == 0
    assert main(args + ["--resume"]) == EXIT_BAD_INPUT
    assert "not a partial render" in capsys.readouterr().err


def test_checkpoints_let_a_killed_render_resume_bit_identically(scene, reference, tmp_path):
    """``--checkpoint 0`` saves after every chunk: SIGKILL (no chance to save) mid-render
    still leaves a consistent partial EXR and state, and the resume is bit-identical."""
    from usd_brdf.render.files import render_to_file

    out = tmp_path / "beauty.exr"
    code, _, stderr = _interrupt(scene, out, signal.SIGKILL, 3 * W * H * 4, "--checkpoint", "0")
    assert code == -signal.SIGKILL
    record = partial_header(out)
    assert record is not None and 4 <= record["spp_done"] < SPP, stderr
    names = [p.name for p in state_files(out)]
    # the state the EXR names is there; a kill between the EXR's write and the removal of
    # the state before it leaves that older one too (swept by the resume)
    assert record["state"] in names and len(names) <= 2, names
    result = render_to_file(scene, out, RenderSettings(W, H, SPP, SEED, 8, threads=2), resume=True)
    assert not result.partial
    assert np.array_equal(_read(out)[0], reference)
    assert state_files(out) == []
