"""Acquisition through the simulator over real sockets: the issue's acceptance criteria."""

from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.cli import EXIT_INTERRUPTED, EXIT_OK, EXIT_STORAGE, main
from usd_brdf.device.acquire import JOURNAL, RAW
from usd_brdf.device.journal import Journal, JournalError, JournalWriteError
from usd_brdf.device.plan import load_plan
from usd_brdf.raw import Flag, read_raw_npz
from tests.conftest import plan_text

CLI = [sys.executable, "-m", "usd_brdf.cli"]


def write_plan(path: Path, n_incident: int, n_planes: int, step: float) -> Path:
    planes = [round(360.0 * k / n_planes, 3) for k in range(n_planes)]
    incidents = [(round(10.0 + 60.0 * k / max(n_incident - 1, 1), 3), (37.0 * k) % 360, planes)
                 for k in range(n_incident)]
    path.write_text(plan_text(incidents, step))
    return path


class Simulator:
    def __init__(self, tmp: Path, *args: str):
        self.truth = tmp / f"truth-{len(list(tmp.glob('truth-*')))}.jsonl"
        self.proc = subprocess.Popen(
            CLI + ["device", "simulate", "--material", "silk_lining", "--listen", "127.0.0.1:0",
                   "--seed", "11", "--truth", str(self.truth), *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.url = self.proc.stdout.readline().strip()
        assert self.url.startswith("socket://127.0.0.1:"), self.proc.stderr.read()

    def records(self) -> dict[str, dict]:
        out = {}
        for line in self.truth.read_text().splitlines():
            r = json.loads(line)
            if "id" in r:
                out[r["id"]] = r
        return out

    def stop(self):
        self.proc.terminate()
        self.proc.communicate(timeout=10)       # waits, and closes the pipes


@pytest.fixture
def simulator(tmp_path):
    sims = []

    def start(*args):
        sims.append(Simulator(tmp_path, *args))
        return sims[-1]

    yield start
    for s in sims:
        s.stop()


def acquire(url, plan, out, *extra, timeout=0.2):
    return subprocess.run(CLI + ["acquire", "--device", url, "--plan", str(plan), "--out", str(out),
                                 "--timeout", str(timeout), *extra], capture_output=True, text=True)


def wait_until(condition, seconds: float = 60.0) -> None:
    """Poll ``condition`` until it holds (a hang guard of ``seconds``, never a timing assertion)."""
    deadline = time.monotonic() + seconds
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)


def journal_points(out: Path) -> list[int]:
    j, _ = Journal.resume(out / JOURNAL, load_plan_digest(out))
    j.close()
    return [r["point"] for r in j.records]


def load_plan_digest(out: Path) -> str:
    first = (out / JOURNAL).read_bytes().split(b"\n", 1)[0]
    return json.loads(first.rsplit(b"*", 1)[0])["plan_digest"]


def assert_complete(plan_path: Path, out: Path):
    plan = load_plan(plan_path)
    raw = read_raw_npz(out / RAW)
    missing = {m["point"] for m in raw.provenance["missing_points"]}
    points = journal_points(out)
    assert len(points) == len(set(points)), "duplicate journal records"
    assert set(raw.ids) | missing == set(range(len(plan))), "gaps"
    assert not set(raw.ids) & missing
    return raw, plan


def test_uninterrupted_scan(simulator, tmp_path):
    sim = simulator()
    plan = write_plan(tmp_path / "p.toml", 3, 8, 10.0)
    done = acquire(sim.url, plan, tmp_path / "a", "--log", str(tmp_path / "device.log"))
    assert done.returncode == EXIT_OK, done.stderr
    log = (tmp_path / "device.log").read_text()
    assert "<< b'" in log and ">> b'" in log and " MEAS*" in log  # both directions of every exchange
    raw, p = assert_complete(plan, tmp_path / "a")
    assert raw.provenance["plan_digest"] == p.digest and raw.provenance["device"].startswith("usd_brdf SIM-GONIO-1")
    assert raw.provenance["missing_points"], "the blind spot near retro-reflection is reported"
    assert all(m["reason"].startswith("BLIND_SPOT") for m in raw.provenance["missing_points"])
    assert np.all((raw.phi_o >= 0) & (raw.phi_o < 2 * np.pi))
    truth = sim.records()
    assert all("f_true" in t and "outlier" in t for t in truth.values())


def test_plan_settings_are_validated_before_the_scan(simulator, tmp_path):
    sim = simulator()
    plan = write_plan(tmp_path / "p.toml", 1, 2, 40.0)
    plan.write_text(plan.read_text() + "\n[device]\nintegration_ms = 0\n")
    bad = acquire(sim.url, plan, tmp_path / "b")
    assert bad.returncode == 3 and "[device] 0 outside [1, 10000]" in bad.stderr
    good = write_plan(tmp_path / "q.toml", 1, 2, 40.0)
    good.write_text(good.read_text() + "\n[device]\nintegration_ms = 250\n")
    assert acquire(sim.url, good, tmp_path / "g").returncode == EXIT_OK
    assert read_raw_npz(tmp_path / "g" / RAW).provenance["device_settings"] == {"integration_ms": 250}


def test_fifty_kills_then_resume_equal_an_uninterrupted_run(simulator, tmp_path):
    sim = simulator()
    plan = write_plan(tmp_path / "p.toml", 4, 12, 5.0)  # 4 x 12 x 17 = 816 points
    ref = acquire(sim.url, plan, tmp_path / "ref")
    assert ref.returncode == EXIT_OK, ref.stderr
    rng = random.Random(20261214)
    out = tmp_path / "killed"
    started = False
    for _ in range(50):
        args = CLI + ["acquire", "--device", sim.url, "--plan", str(plan), "--out", str(out), "--timeout", "0.2"]
        if started:
            args.append("--resume")
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # Kill at a random moment of the scan, not of Python's start-up (a second or more on a busy machine).
        size = (out / JOURNAL).stat().st_size if (out / JOURNAL).exists() else -1
        wait_until(lambda: proc.poll() is not None or ((out / JOURNAL).exists() and
                                                        (out / JOURNAL).stat().st_size > size))
        time.sleep(rng.uniform(0.0, 0.6))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        started = started or (out / JOURNAL).exists()
    final = acquire(sim.url, plan, out, "--resume")
    assert final.returncode == EXIT_OK, final.stderr
    a, _ = assert_complete(plan, tmp_path / "ref")
    b, _ = assert_complete(plan, out)
    assert np.array_equal(a.ids, b.ids)
    for name in ("theta_i", "phi_i", "theta_o", "phi_o", "values", "sigma", "flags"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_link_faults_lose_nothing(simulator, tmp_path):
    sim = simulator("--fault-rate", "0.01", "--stall", "0.3")
    plan = write_plan(tmp_path / "p.toml", 5, 12, 5.0)  # 1020 points
    done = acquire(sim.url, plan, tmp_path / "f", timeout=0.1)
    assert done.returncode == EXIT_OK, done.stderr
    raw, p = assert_complete(plan, tmp_path / "f")
    assert len(p) >= 1000 and len(raw) >= 1000
    assert raw.provenance["driver"]["retries"] > 0, "faults were injected"
    truth = sim.records()
    for k, mid in enumerate(raw.provenance["device_measurement_ids"]):
        t = truth[mid]
        assert [float(v) for v in t["v"]] == list(raw.values[k]), f"sample {raw.ids[k]} differs from the device"
        assert math.isclose(raw.theta_i[k], math.radians(t["reached"][0]), abs_tol=1e-12)
        assert math.isclose(raw.theta_o[k], math.radians(t["reached"][2]), abs_tol=1e-12)


def test_device_reset_mid_scan_re_homes_without_stale_positions(simulator, tmp_path):
    sim = simulator("--reset-after", "120")
    plan = write_plan(tmp_path / "p.toml", 3, 8, 10.0)
    done = acquire(sim.url, plan, tmp_path / "r")
    assert done.returncode == EXIT_OK, done.stderr
    raw, p = assert_complete(plan, tmp_path / "r")
    assert raw.provenance["driver"]["rehomed"] >= 1
    truth = sim.records()
    by_index = {pt.index: pt for pt in p.points}
    for k, mid in enumerate(raw.provenance["device_measurement_ids"]):
        commanded = truth[mid]["commanded"]
        pt = by_index[int(raw.ids[k])]
        want = [math.degrees(x) for x in (pt.theta_i, pt.phi_i, pt.theta_o, pt.phi_o)]
        assert np.allclose(commanded, want, atol=1e-5), f"point {pt.index} measured at stale positions"
    assert any(mid.startswith("2.") for mid in raw.provenance["device_measurement_ids"])


def test_link_loss_is_resumable(simulator, tmp_path):
    sim = simulator("--hangup-after", "150")  # the link goes for good: the simulator exits
    plan = write_plan(tmp_path / "p.toml", 3, 8, 10.0)
    out = tmp_path / "l"
    lost = acquire(sim.url, plan, out)
    assert lost.returncode == EXIT_INTERRUPTED, lost.stderr
    assert "--resume" in lost.stderr and "the link is lost" in lost.stderr and not (out / RAW).exists()
    assert sim.proc.wait(10) == 0
    j, torn = Journal.resume(out / JOURNAL, load_plan(plan).digest)  # intact
    j.close()
    assert torn == 0 and len(j.records) > 10
    back = simulator()  # the same instrument plugged in again (same serial), on a new port
    done = acquire(back.url, plan, out, "--resume")
    assert done.returncode == EXIT_OK, done.stderr
    assert_complete(plan, out)


def test_torn_tail_is_repaired(simulator, tmp_path):
    sim = simulator()
    plan = write_plan(tmp_path / "p.toml", 2, 4, 10.0)
    out = tmp_path / "t"
    assert acquire(sim.url, plan, out).returncode == EXIT_OK
    data = (out / JOURNAL).read_bytes()
    lines = data.splitlines(keepends=True)
    (out / JOURNAL).write_bytes(b"".join(lines[:20]) + lines[20][:17])  # a crash mid-write
    again = acquire(sim.url, plan, out, "--resume")
    assert again.returncode == EXIT_OK, again.stderr
    assert "repaired the journal's torn tail (17 bytes)" in again.stdout
    assert_complete(plan, out)


def test_fsync_failure_stops_and_accepts_nothing_more(simulator, tmp_path, monkeypatch, capsys):
    sim = simulator()
    plan = write_plan(tmp_path / "p.toml", 2, 4, 10.0)
    out = tmp_path / "s"
    import usd_brdf.device.journal as journal_module

    calls = {"n": 0}
    real_fsync = os.fsync

    def failing_fsync(fd):
        calls["n"] += 1
        if calls["n"] > 25:
            raise OSError(5, "Input/output error")
        real_fsync(fd)

    monkeypatch.setattr(journal_module, "_fsync", failing_fsync)
    code = main(["acquire", "--device", sim.url, "--plan", str(plan), "--out", str(out), "--timeout", "0.2"])
    assert code == EXIT_STORAGE
    assert "cannot make the journal durable" in capsys.readouterr().err
    assert not (out / RAW).exists()
    monkeypatch.setattr(journal_module, "_fsync", real_fsync)
    j, _ = Journal.resume(out / JOURNAL, load_plan(plan).digest)
    assert len(j.records) <= 25  # header + at most the records that were fsynced (one may be written, not durable)
    j.failed = "earlier failure"
    with pytest.raises(JournalWriteError, match="no record accepted"):
        j.append({"type": "sample", "point": 999})
    j.close()


def test_journal_damage_and_plan_mismatch_are_refused(simulator, tmp_path):
    sim = simulator()
    plan = write_plan(tmp_path / "p.toml", 2, 4, 10.0)
    out = tmp_path / "d"
    assert acquire(sim.url, plan, out).returncode == EXIT_OK
    other = write_plan(tmp_path / "q.toml", 2, 4, 20.0)
    mismatch = acquire(sim.url, other, out, "--resume")
    assert mismatch.returncode == 3 and "journal is for plan" in mismatch.stderr
    data = bytearray((out / JOURNAL).read_bytes())
    data[data.index(b"\n") + 10] ^= 0x01  # a byte inside the second line
    (out / JOURNAL).write_bytes(bytes(data))
    with pytest.raises(JournalError, match="line 2 is damaged"):
        Journal.resume(out / JOURNAL, load_plan(plan).digest)
    again = acquire(sim.url, plan, out)  # no --resume: an existing journal is never overwritten
    assert again.returncode == 3 and "already exists" in again.stderr


def test_saturation_is_flagged(tmp_path):
    from usd_brdf.device.simulator import Defects, SimulatedDevice
    from usd_brdf.device.protocol import Command

    dev = SimulatedDevice("ggx_sharp", defects=Defects(noise=0.0, outlier_rate=0.0, saturation=1.0))
    for c in (Command(1, "HOME"), Command(2, "SRC", ("30.0", "0.0")), Command(3, "DET", ("30.0", "180.0"))):
        assert dev.handle(c).ok
    reply = dev.handle(Command(4, "MEAS"))
    assert "sat=1" in reply.fields
    assert int(Flag.SATURATED) & Flag.excluded()


def test_resume_on_another_device_is_refused(simulator, tmp_path):
    plan = write_plan(tmp_path / "p.toml", 2, 4, 10.0)
    out = tmp_path / "o"
    first = simulator()
    assert acquire(first.url, plan, out).returncode == EXIT_OK
    other = Simulator(tmp_path, "--seed", "99")  # a different instrument (serial sim-...-99)
    try:
        again = acquire(other.url, plan, out, "--resume")
    finally:
        other.stop()
    assert again.returncode == 3 and "the device now attached is" in again.stderr
