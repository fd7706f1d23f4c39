"""Shared test fixtures: paths to the real data, seeded generators, hypothesis profiles."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

# Compiled kernels make the first call slow; CI runs are derandomised (reproducible).
settings.register_profile("dev", deadline=None, max_examples=200)
settings.register_profile("ci", deadline=None, max_examples=200, derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

REPO = Path(__file__).resolve().parents[1]
SHIPPED_PROBE = REPO / "assets" / "hdri" / "courtyard.exr"     # the CC0 probe the repository ships
#: Where the real data lives, by kind: the test data (tests/data/README.md), then the product's copies.
REAL_DATA = {"hdri": (REPO / "tests" / "data" / "hdri", REPO / "assets" / "hdri"),
             "mbsdf": (REPO / "tests" / "data" / "mbsdf", REPO / "assets" / "tables")}
SUFFIX = {"hdri": ".exr", "mbsdf": ".mbsdf"}


def real_files(kind: str) -> list[Path]:
    """Every real file of ``kind`` ("hdri" or "mbsdf") the repository ships, sorted by name."""
    return sorted((p for folder in REAL_DATA[kind] for p in folder.glob(f"*{SUFFIX[kind]}")), key=lambda p: p.name)


def real_file(kind: str, name: str) -> Path:
    """One real file of ``kind`` by name (CC0 probes and measured BSDFs shipped in the repository)."""
    for folder in REAL_DATA[kind]:
        if (folder / name).is_file():
            return folder / name
    raise FileNotFoundError(f"{name}: not among the repository's real {kind} data ({REAL_DATA[kind]})")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def mbsdf_files() -> list[Path]:
    return real_files("mbsdf")


def hemisphere(rng: np.random.Generator, n: int, min_cos: float = 0.0) -> np.ndarray:
    """Directions uniform over the upper hemisphere with cos(theta) > min_cos, (n, 3)."""
    out = np.empty((0, 3))
    while len(out) < n:
        v = rng.normal(size=(2 * n, 3))
        v[:, 2] = np.abs(v[:, 2])
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        out = np.concatenate([out, v[v[:, 2] > min_cos]])
    return out[:n]


def plan_text(incidents, step: float, stop: float = 80.0, name: str = "test") -> str:
    """A scan plan TOML: ``incidents`` is a list of (theta_deg, phi_deg, planes_deg)."""
    rows = ["[plan]", f'name = "{name}"', f"theta_o_deg = {{ start = 0.0, stop = {stop}, step = {step} }}", ""]
    for theta, phi, planes in incidents:
        rows += ["[[incident]]", f"theta_deg = {float(theta)}", f"phi_deg = {float(phi)}",
                 "planes_deg = [" + ", ".join(f"{float(p)}" for p in planes) + "]", ""]
    return "\n".join(rows)


def _sigint_ignored() -> bool:
    import signal

    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN


#: Whether this test process started with SIGINT ignored. A command started in the background
#: by a non-interactive shell (``cmd &`` without job control, as some CI runners launch their
#: script) has SIGINT and SIGQUIT ignored, and an ignored disposition is inherited across fork
#: and exec, so pytest, its xdist workers and every child they start ignore Ctrl-C's signal.
SIGINT_IGNORED_AT_START = _sigint_ignored()


def sigint_as_in_a_terminal() -> None:
    """``preexec_fn`` for a child that a test interrupts with SIGINT: the default disposition,
    as under a terminal's Ctrl-C, whatever this test process has.

    A Python started with SIGINT ignored never raises KeyboardInterrupt. In one CI run
    (2026-12-17) the SIGINT tests saw their child ignore the signal (a demo that ran on, a
    scan that completed), while they passed by hand. In the next CI run all four SIGINT tests,
    on both xdist workers, found SIGINT ignored: most likely the runner starts the suite so
    (:data:`SIGINT_IGNORED_AT_START`); ``bash -c 'pytest ... &'`` reproduces it here.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def warn_if_sigint_ignored() -> None:
    """Say so when this test process ignores SIGINT, and whether it inherited that or a test did it."""
    import warnings

    if not _sigint_ignored():
        return
    if SIGINT_IGNORED_AT_START:
        warnings.warn("this test process was started with SIGINT ignored (e.g. a background job of a "
                      "non-interactive shell); the child gets the default disposition back")
    else:
        warnings.warn("this test process ignores SIGINT, though it did not at start: a test before this one left it so")


def run_cli(capsys, *argv):
    """``usd-brdf argv...`` in-process: (exit code, stdout, stderr)."""
    from usd_brdf.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --- running under pytest-xdist (the README's test command: -n auto --dist loadgroup) ------------


def pytest_configure(config):
    """In the xdist controller, before the workers start: compile the table lookup and render kernels into
    numba's cache once, in one process per worker (tests/numba_warm.py), instead of once per worker.
    A no-op apart from loading the cache when it is already warm."""
    workers = getattr(config.option, "numprocesses", None)
    if hasattr(config, "workerinput") or not isinstance(workers, int) or workers < 1:
        return
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(REPO))
    procs = [subprocess.Popen([sys.executable, "-m", "tests.numba_warm", str(k), str(workers)], cwd=REPO, env=env)
             for k in range(workers)]
    failed = [p.args for p in procs if p.wait() != 0]
    if failed:
        raise pytest.UsageError(f"the numba warm-up failed: {failed}")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under ``--dist loadgroup``, tests of a module whose fixtures are module- or class-scoped run
    on one worker (``xdist_group`` named after the module), so those fixtures are built once; every
    other test is scheduled on its own, whichever worker is free (a long file no longer sets a floor)."""
    for item in items:
        if item.get_closest_marker("xdist_group"):
            continue
        defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
        if any(fd[-1].scope in ("module", "class", "package") for fd in defs.values() if fd):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
