"""Every package and the schema plugin are in what pip installs."""

from __future__ import annotations

import tomllib

from tests.conftest import REPO


def test_every_python_package_is_listed_for_setuptools():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "usd_brdf").rglob("*.py")}
    assert found <= listed, f"add to pyproject.toml [tool.setuptools] packages: {sorted(found - listed)}"
    assert config["package-dir"]["usd_brdf.schemas"] == "schemas"
    data = config["package-data"]
    assert {"*.json", "*.usda"} <= set(data["usd_brdf.schemas.usdBrdf"])
    assert {"*.usda", "*.md"} <= set(data["usd_brdf.schemas.usdBrdf.shaders"])
