"""The usdBrdf schema plugin: generated files up to date, registration, the shader definition."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest

from tests.conftest import REPO

sys.path.insert(0, str(REPO / "tools"))


@pytest.mark.skipif(importlib.util.find_spec("jinja2") is None, reason="usdGenSchema needs jinja2 ('.[tools]')")
def test_generated_schema_files_are_not_stale():
    import gen_schema

    assert gen_schema.stale() == [], "run python tools/gen_schema.py and commit the result"


def test_register_makes_the_schema_and_the_shader_known():
    # a fresh interpreter: the schema registry must not have been built before register()
    code = """
import usd_brdf.usd as u
u.register()
from pxr import Sdf, Sdr, Usd, UsdShade
stage = Usd.Stage.CreateInMemory()
mat = UsdShade.Material.Define(stage, "/M")
assert mat.GetPrim().ApplyAPI("MeasuredBrdfAPI")
assert mat.GetPrim().HasAPI("MeasuredBrdfAPI")
scale = mat.GetPrim().GetAttribute("inputs:usdBrdf:scale")
assert scale.Get() == 1.0, scale.Get()
method = mat.GetPrim().GetAttribute("usdBrdf:provenance:resampleMethod")
assert method.Get() == "none", method.Get()
tokens = method.GetMetadata("allowedTokens")
assert "nurbs" in tokens and "scattered" in tokens, tokens
node = Sdr.Registry().GetShaderNodeByIdentifier("UsdBrdfMeasured")
assert node is not None and node.GetRole() == "surface" and node.GetSourceType() == ""   # as through the env
assert sorted(node.GetShaderInputNames()) == ["scale", "table", "tangentRotation", "tint"]
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_register_after_the_registry_was_built_says_so():
    code = """
from pxr import Usd
Usd.Stage.CreateInMemory()
Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("CollectionAPI")
import usd_brdf.usd as u
try:
    u.register()
except u.UsdError as e:
    print("error:", e)
else:
    print("registered")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("error:") and "must run before the first stage is opened" in out.stdout


def test_usd_brdf_env_lets_another_process_see_schema_and_shader(tmp_path):
    # what a user does before starting usdview: eval the exports, then open USD with no usd_brdf code
    probe = tmp_path / "probe.py"
    probe.write_text("""
from pxr import Sdr, Usd, UsdShade
stage = Usd.Stage.CreateInMemory()
mat = UsdShade.Material.Define(stage, "/M")
assert mat.GetPrim().ApplyAPI("MeasuredBrdfAPI")
assert mat.GetPrim().GetAttribute("inputs:usdBrdf:tangentRotation").Get() == 0.0
node = Sdr.Registry().GetShaderNodeByIdentifier("UsdBrdfMeasured")
assert node is not None and node.GetRole() == "surface"
assert sorted(node.GetShaderInputNames()) == ["scale", "table", "tangentRotation", "tint"]
print("ok")
""")
    script = f'eval "$({sys.executable} -m usd_brdf.cli env)" && {sys.executable} {probe}'
    env = {k: v for k, v in __import__("os").environ.items() if not k.startswith("PXR_")}
    env["PXR_PLUGINPATH_NAME"] = "/nonexistent/other/plugins"          # an existing value is kept, not replaced
    out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, cwd=REPO, env=env)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]
    assert "overridden" not in out.stderr and "####" not in out.stderr, out.stderr[-2000:]   # no USD banners
    exports = subprocess.run(["bash", "-c", f'eval "$({sys.executable} -m usd_brdf.cli env)"; echo "$PXR_PLUGINPATH_NAME"'],
                             capture_output=True, text=True, cwd=REPO, env=env).stdout.strip()
    assert exports.endswith(":/nonexistent/other/plugins") and "schemas/usdBrdf" in exports
