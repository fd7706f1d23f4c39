"""Hostile text inputs: edit lists (JSON), scan plans, presets and compare thresholds (TOML).
Deep nesting, huge integers, non-UTF-8 bytes, non-finite or out-of-range parameters, size
claims and special files are all one-line refusals naming the file and the field."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usd_brdf.compare import CompareError
from usd_brdf.compare.thresholds import load_thresholds
from usd_brdf.device.plan import MAX_POINTS, PlanError, load_plan
from usd_brdf.device.presets import PresetError, load_preset
from usd_brdf.edit.edits import EditError, read_edits
from tests.hostile.test_raw import npz
from tests.hostile.util import SPECIAL, check_refused, refuse, special_file

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


# --- edit lists ----------------------------------------------------------------------

OP = {"author": "a", "time": "t", "reason": "r"}


def edits(*ops) -> str:
    return json.dumps({"formatVersion": 1, "operations": [dict(OP, **o) for o in ops]})


def auto(**params) -> dict:
    return {"op": "auto-outliers", "method": "loo-local-fit", "params": params}


EDIT_CASES = [
    ('{"formatVersion": 1, "operations": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested"),
    ('{"formatVersion": 1' + "0" * 5000 + ', "operations": []}', "integer of 5001 digits"),
    (edits(auto(k=float("nan"))), "NaN"),
    (edits(auto(k=float("inf"))), "Infinity"),
    (edits(auto(k=1e999)).replace("Infinity", "1e999"), "overflows"),
    (edits(auto(k=-1.0)), "params.k"),
    (edits(auto(k=0)), "params.k"),
    (edits(auto(min_log_ratio="big")), "params.min_log_ratio"),
    (edits(auto(k=True)), "params.k"),
    (edits(auto(glare=1.0)), "unknown key"),
    (edits({"op": "auto-outliers", "method": "loo-local-fit", "params": [1, 2]}), "params must be an object"),
    (edits({"op": "exclude", "ids": [1, 2 ** 70]}), "does not fit in int64"),
    (edits({"op": "exclude", "ids": [1.5]}), "ids must be a list of integers"),
    (edits({"op": "drop", "ids": [1]}), "op must be one of"),
    (b'{"formatVersion": 1, "operations": [], "x": "\xff\xfe"}', "not UTF-8"),
    ('{"formatVersion": 1, "operations": [', "not valid JSON"),
    ("[]", "formatVersion"),
]


@pytest.mark.parametrize("text, field", EDIT_CASES, ids=[f for _, f in EDIT_CASES])
def test_edit_list_refused_naming_file_and_field(tmp_path, text, field):
    path = write(tmp_path, "e.json", text)
    refuse(lambda: read_edits(path), str(path), field, error=EditError)


def test_edit_list_byte_limit(tmp_path):
    path = write(tmp_path, "e.json", edits({"op": "exclude", "ids": list(range(1000))}))
    refuse(lambda: read_edits(path, max_bytes=100), str(path), "limit of 100", error=EditError)
    assert len(read_edits(path).operations) == 1


@FAST
@given(doc=st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                        lambda c: st.lists(c, max_size=4) | st.dictionaries(
                            st.sampled_from(["op", "ids", "params", "k", "author", "time", "reason", "method",
                                             "formatVersion", "operations"]), c, max_size=5),
                        max_leaves=30))
def test_any_json_edit_list_is_read_or_refused_cleanly(tmp_path, doc):
    path = write(tmp_path, "any.json", json.dumps({"formatVersion": 1, "operations": [doc]}))
    try:
        read_edits(path)
    except EditError as e:
        assert "\n" not in str(e) and str(path) in str(e)


# --- scan plans ----------------------------------------------------------------------

PLAN = """[plan]
name = "p"
theta_o_deg = { start = 0.0, stop = 80.0, step = 10.0 }
"""


def incident(planes: str = "[0.0, 90.0]", extra: str = "") -> str:
    return f"[[incident]]\ntheta_deg = 30.0\nplanes_deg = {planes}\n{extra}"


def huge_plan() -> str:
    """7.8 KB of TOML expanding to 9e8 points: 1000 planes x 900,001 theta_o steps."""
    planes = ", ".join(f"{i * 0.36:.2f}" for i in range(1000))
    return ("[plan]\nname = \"huge\"\ntheta_o_deg = { start = 0.0, stop = 90.0, step = 0.0001 }\n"
            + incident(f"[{planes}]"))


PLAN_CASES = [
    (huge_plan(), "incident[0].theta_o_deg has 900001 steps"),
    (PLAN.replace("step = 10.0", "step = 0.001") + incident("[" + ", ".join(["1.0"] * 300) + "]"),
     "incident[0] adds 300 planes x 80001 theta_o steps"),
    (PLAN + "a = " + "[" * 5000 + "]" * 5000 + "\n" + incident(), "nested too deeply"),
    (PLAN + incident(extra="phi_deg = 1" + "0" * 5000 + "\n"), "not valid TOML"),
    (PLAN + incident(extra="phi_deg = nan\n"), "incident[0].phi_deg"),
    (PLAN + incident(extra="phi_deg = inf\n"), "incident[0].phi_deg"),
    (PLAN + incident("[0.0, -5.0]"), "incident[0].planes_deg[1]"),
    (PLAN + incident("[0.0, nan]"), "incident[0].planes_deg[1]"),
    (PLAN.replace("step = 10.0", "step = -1.0") + incident(), "step"),
    (PLAN.replace("step = 10.0", "step = nan") + incident(), "step"),
    (PLAN + incident(extra="holes = [" + ", ".join(["{ phi_deg = [0.0, 1.0], theta_o_deg = [0.0, 1.0] }"] * 300)
                     + "]\n"), "holes lists 300 holes"),
    (PLAN + incident(extra="holes = [{ phi_deg = [0.0, 400.0], theta_o_deg = [0.0, 1.0] }]\n"), "holes[0].phi_deg[1]"),
    ("incident = [1, 2]\n" + PLAN, "incident[0] must be a table"),
    (PLAN + incident() + "[device]\nintegration_ms = 99999999999999\n", "[device] settings"),
    (PLAN + incident() + "[device]\naverages = -1\n", "[device] settings"),
    (b"[plan]\nname = \"\xff\xfe\"\n", "not UTF-8"),
    ("[plan]\nname = \"" + "n" * 1000 + "\"\n" + incident(), "name"),
]


@pytest.mark.parametrize("text, field", PLAN_CASES, ids=[f for _, f in PLAN_CASES])
def test_plan_refused_naming_file_and_field(tmp_path, text, field):
    path = write(tmp_path, "plan.toml", text)
    refuse(lambda: load_plan(path), str(path), field, error=PlanError)


def test_plan_limit_is_documented_and_can_be_raised(tmp_path):
    path = write(tmp_path, "plan.toml", PLAN + incident())
    refuse(lambda: load_plan(path, max_points=10), str(path), "limit of 10 points", error=PlanError)
    assert len(load_plan(path)) == 18 and MAX_POINTS >= 51_660  # the shipped dense plan


@FAST
@given(theta=st.floats(allow_nan=True, allow_infinity=True), phi=st.floats(allow_nan=True, allow_infinity=True),
       step=st.floats(allow_nan=True, allow_infinity=True, min_value=None))
def test_any_plan_numbers_expand_or_are_refused_cleanly(tmp_path, theta, phi, step):
    def toml(x: float) -> str:
        return "nan" if x != x else ("inf" if x > 0 else "-inf") if abs(x) == float("inf") else repr(x)

    text = (f"[plan]\nname = \"p\"\ntheta_o_deg = {{ start = 0.0, stop = 80.0, step = {toml(step)} }}\n"
            f"[[incident]]\ntheta_deg = {toml(theta)}\nphi_deg = {toml(phi)}\nplanes_deg = [0.0]\n")
    path = write(tmp_path, "any.toml", text)
    try:
        plan = load_plan(path)
    except PlanError as e:
        assert "\n" not in str(e) and str(path) in str(e)
    else:
        assert 0 < len(plan) <= MAX_POINTS


# --- presets -------------------------------------------------------------------------

PRESET = "[preset]\nmaterial = 'silk_lining'\n"

PRESET_CASES = [
    (PRESET + "[defects]\nnoise = nan\n", "[defects] noise"),
    (PRESET + "[defects]\nnoise = inf\n", "[defects] noise"),
    (PRESET + "[defects]\nnoise = 2.0\n", "[defects] noise must lie in [0, 1]"),
    (PRESET + "[defects]\noutlier_rate = -0.1\n", "[defects] outlier_rate"),
    (PRESET + "[defects]\njitter_deg = 1000.0\n", "[defects] jitter_deg"),
    (PRESET + "[defects]\nsaturation = true\n", "[defects] saturation"),
    (PRESET + "seed = -1\n", "seed"),
    (PRESET + "seed = 1" + "0" * 30 + "\n", "seed"),
    (PRESET + "seed = 1" + "0" * 5000 + "\n", "not valid TOML"),
    (PRESET + "description = 5\n", "description"),
    ("preset = 5\n", "expected [preset]"),
    ("[preset]\nmaterial = [1, 2]\n", "material"),
    (PRESET + "x = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    (b"[preset]\nmaterial = '\xc3\x28'\n", "not UTF-8"),
    (PRESET + "[defects]\nnoise = { a = 1 }\n", "[defects] noise"),
]


@pytest.mark.parametrize("text, field", PRESET_CASES, ids=[f for _, f in PRESET_CASES])
def test_preset_refused_naming_file_and_field(tmp_path, text, field):
    path = write(tmp_path, "p.toml", text)
    refuse(lambda: load_preset(path), str(path), field, error=PresetError)


# --- compare thresholds -------------------------------------------------------------

THRESHOLD_CASES = [
    ("[thresholds]\nflip_mean = { warn = nan, fail = 0.1 }\n", "flip_mean"),
    ("[thresholds]\nflip_mean = { warn = 0.05, fail = inf }\n", "flip_mean"),
    ("[thresholds]\nflip_mean = { warn = -1.0, fail = 0.1 }\n", "flip_mean"),
    ("[thresholds]\nflip_mean = { warn = true, fail = 0.1 }\n", "flip_mean"),
    ("[thresholds]\nflip_mean = { warn = 0.5, fail = 0.1 }\n", "expected 0 <= warn <= fail"),
    ("[thresholds]\nsharpness = { warn = 0.5, fail = 0.9 }\n", "unknown metric"),
    ("thresholds = 5\n", "[thresholds]"),
    ("regions = 5\n", "regions"),
    ("[regions]\nface = 3\n", "[regions.face]"),
    ("[thresholds]\nflip_mean = { warn = 1" + "0" * 5000 + ", fail = 0.1 }\n", "not valid TOML"),
    ("x = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    (b"[thresholds]\n# \xff\n", "not UTF-8"),
    ("[other]\n", "unknown table"),
]


@pytest.mark.parametrize("text, field", THRESHOLD_CASES, ids=[f for _, f in THRESHOLD_CASES])
def test_thresholds_refused_naming_file_and_field(tmp_path, text, field):
    path = write(tmp_path, "t.toml", text)
    refuse(lambda: load_thresholds(path), str(path), field, error=CompareError)


# --- only regular files ---------------------------------------------------------------


@pytest.mark.parametrize("kind", SPECIAL)
@pytest.mark.parametrize("reader, error", [(read_edits, EditError), (load_plan, PlanError),
                                           (load_preset, PresetError), (load_thresholds, CompareError)],
                         ids=["edits", "plan", "preset", "thresholds"])
def test_texts_only_from_regular_files(tmp_path, kind, reader, error):
    path = special_file(tmp_path, kind, ".json" if reader is read_edits else ".toml")
    refuse(lambda: reader(path), str(path), kind, error=error)


# --- through the CLI -----------------------------------------------------------------


def test_cli_refuses_hostile_texts(tmp_path):
    raw = npz(tmp_path / "raw.npz")
    deep = write(tmp_path, "deep.json", '{"formatVersion": 1, "operations": ' + "[" * 200_000 + "]" * 200_000 + "}")
    check_refused(tmp_path, ["clean", raw, "--edits", deep, "--out", tmp_path / "c.npz"], "deep.json", "nested")
    nan = write(tmp_path, "nan.json", edits(auto(k=float("nan"))))
    check_refused(tmp_path, ["clean", raw, "--edits", nan, "--out", tmp_path / "c.npz"], "nan.json", "NaN")
    fifo = special_file(tmp_path, "a FIFO", ".json")
    check_refused(tmp_path, ["clean", raw, "--edits", fifo, "--out", tmp_path / "c.npz"], "special.json", "a FIFO")
    plan = write(tmp_path, "huge.toml", huge_plan())
    check_refused(tmp_path, ["acquire", "--device", "socket://127.0.0.1:9", "--plan", plan, "--out", tmp_path / "s"],
                  "huge.toml", "theta_o_deg")
    preset = write(tmp_path, "bad_preset.toml", PRESET + "[defects]\nnoise = nan\n")
    check_refused(tmp_path, ["device", "simulate", "--preset", preset, "--listen", "127.0.0.1:0"],
                  "bad_preset.toml", "noise")
    assert not (tmp_path / "c.npz").exists()
