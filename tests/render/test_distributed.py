"""Dask scale-out: the image for a seed is identical with 1 and 2 workers, and with threads;
on a real ``dask scheduler`` with two ``dask worker`` processes on loopback as well,
where each worker loads the scene once for every chunk and render of it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.errors import SceneError
from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
from tests.conftest import real_file
from tests.render import scenes

DASK = Path(sys.executable).with_name("dask")


def test_one_and_two_workers_give_the_same_image(tmp_path):
    from usd_brdf.render.distributed import dask_client, render_distributed

    path = scenes.sphere_in_dome(tmp_path / "scene.usda", probe=real_file("hdri", "city.exr"))
    settings = RenderSettings(32, 24, 12, seed=9)
    local = render_scene(Tracer(load_scene(path)), settings)
    one = render_distributed(path, settings, workers=1)
    with dask_client(workers=2) as client:
        # LocalCluster workers run one thread of numba and BLAS each.
        env = client.run(lambda: {k: os.environ.get(k) for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS",
                                                                  "MALLOC_TRIM_THRESHOLD_")})
        # ... and glibc's own malloc thresholds: not the nanny's MALLOC_TRIM_THRESHOLD_, in them or in us
        assert len(env) == 2 and all(e == {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                                           "MALLOC_TRIM_THRESHOLD_": None} for e in env.values())
        assert os.environ.get("MALLOC_TRIM_THRESHOLD_") is None
        two = render_distributed(path, settings, client=client)
        # --max-triangles reaches the workers' scene loads (it used to stay with the client).
        with pytest.raises(SceneError, match="max-triangles"):
            render_distributed(path, settings, client=client, max_triangles=100)
    assert np.array_equal(one, two)
    assert np.array_equal(one, local)
    assert one.shape == (24, 32, 3) and one.mean() > 0


_PAGE_FAULTS = """
import resource
import numpy as np
from usd_brdf.render.distributed import undo_nanny_malloc_trim

def faults():                           # minor page faults of 200 allocations of 2 MiB
    start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(200):
        a = np.ones(1 << 18)
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start

before = faults()
undo_nanny_malloc_trim()
print(before, faults())
"""


def test_a_worker_under_the_nannys_malloc_setting_reuses_its_arrays_again():
    """``dask worker``'s nanny sets MALLOC_TRIM_THRESHOLD_=65536, which freezes glibc's mmap
    threshold: every array above 128 KiB is mapped and faulted in afresh (the renderer ran
    1.75x slower on one worker than in a plain process). The tasks undo it."""
    env = dict(os.environ, MALLOC_TRIM_THRESHOLD_="65536")
    out = subprocess.run([sys.executable, "-c", _PAGE_FAULTS], env=env, capture_output=True, text=True, check=True)
    before, after = (int(x) for x in out.stdout.split())
    assert before > 50_000 and after < before / 20, (before, after)


@pytest.fixture
def cluster(tmp_path):
    """``dask scheduler`` and two single-thread ``dask worker`` processes on 127.0.0.1."""
    if not DASK.is_file():
        pytest.skip(f"no dask command beside {sys.executable}")
    address_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(address_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 120
        while not address_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(address_file.read_text())["address"]
        for name in ("w1", "w2"):
            procs.append(subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                           "--host", "127.0.0.1", "--no-dashboard", "--name", name],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path))
        from dask.distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            yield address, client
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def test_scheduler_with_two_worker_processes_is_bit_identical_and_loads_once(cluster, tmp_path):
    from usd_brdf.render.distributed import render_distributed, worker_stats

    address, client = cluster
    path = scenes.sphere_in_dome(tmp_path / "scene.usda", probe=real_file("hdri", "city.exr"))
    tracer = Tracer(load_scene(path))
    for seed in (4, 5):                                    # two renders of one scene: loaded once per worker
        settings = RenderSettings(40, 30, 24, seed=seed)
        remote = render_distributed(path, settings, scheduler=address)
        assert np.array_equal(remote, render_scene(tracer, settings))
    stats = client.run(worker_stats)
    assert len(stats) == 2
    assert all(s["loads"] <= 1 for s in stats.values()) and sum(s["loads"] for s in stats.values()) >= 1
    assert sum(s["hits"] for s in stats.values()) >= 10      # 12 chunks in all, at most one load per worker
