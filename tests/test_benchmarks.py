"""The benchmarks run and report what they claim (never asserting on wall-clock time)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import REPO


def test_table_lookup_benchmark_reports_equal_results():
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_table_lookup.py"), "--queries", "20000", "--rounds", "2", "--repeats", "1"],
        capture_output=True, text=True, check=True, cwd=REPO,
    )
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1
    result = json.loads(lines[0])
    assert set(result) >= {"usd_brdf_lookups_per_s", "scipy_rgi_lookups_per_s", "ratio", "ratio_min",
                           "ratio_max", "max_rel_diff"}
    assert result["ratio_min"] <= result["ratio"] <= result["ratio_max"]
    assert result["max_rel_diff"] < 1e-5
    assert result["queries"] == 20000


def test_acquire_benchmark_reports_its_shares():
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_acquire.py"), "--points", "300"],
        capture_output=True, text=True, check=True, cwd=REPO, timeout=300,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["points"] >= 300 and result["samples_stored"] > 0.9 * result["points"]
    shares = result["share_waiting_for_device"] + result["share_journal_fsync"] + result["share_driver"]
    assert abs(shares - 1.0) < 0.01
    assert result["retries"] == 0


def test_resample_benchmark_reports_both_methods():
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_resample.py"), "--quick", "--materials", "cotton_shirt"],
        capture_output=True, text=True, check=True, cwd=REPO, timeout=900,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    row = result["accuracy"]["cotton_shirt"]
    for method in ("nurbs", "scattered"):
        for kind in ("held_out", "leave_one_out", "random_incident"):
            assert 0.0 <= row[method][kind]["median"] <= row[method][kind]["p95"]
    assert row["nurbs"]["held_out"]["median"] <= 0.02
    speed = result["speed"]
    assert speed["scattered_over_nurbs"] == pytest.approx(speed["scattered_seconds"] / speed["nurbs_seconds"], rel=0.02)


def test_publish_benchmark_resolves_every_table():
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_publish.py"), "--materials", "2"],
        capture_output=True, text=True, check=True, cwd=REPO, timeout=300,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["materials"] == 2
    assert result["publish_s"] > 0 and result["bind_s"] > 0 and result["resolve_per_material_ms"] > 0


def test_render_benchmark_reports_its_ratios():
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_render.py"), "--res", "32", "--spp", "4"],
        capture_output=True, text=True, check=True, cwd=REPO, timeout=600,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["usd_brdf_samples_per_s"] > 0 and result["raw_embree_rays_per_s"] > 0
    assert 0 < result["vertex_share_of_raw_embree"] < 1 and result["rays_per_path"] > 1
    assert abs(sum(result["profile_share"].values())) <= 1.0
    for variant in ("scalar_rgb", "llvm_ad_rgb"):
        if f"ratio_to_{variant}" in result:
            assert result[f"mean_rel_diff_{variant}"] < 0.1      # same scene: the images agree


def test_compare_benchmark_reports_its_phases():
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_compare.py"), "--size", "512", "270"],
                         capture_output=True, text=True, check=True, cwd=REPO, timeout=600)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert (result["width"], result["height"]) == (512, 270) and result["target_s"] is None
    assert set(result["timings_s"]) >= {"read", "display", "flip", "de2000", "report"}
    assert result["verdict"] in ("pass", "warn", "fail") and 0 < result["flip_mean"] < 1
