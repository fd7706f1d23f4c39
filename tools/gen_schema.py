"""Regenerate the codeless usdBrdf schema plugin from schemas/usdBrdf/schema.usda.

Runs usd-core's ``python -m pxr.Usd.usdGenSchema`` (it needs jinja2: ``pip install
'.[tools]'``) into a temporary folder, fills in the plugin paths usdGenSchema leaves as
placeholders for a resource-only plugin, and writes ``plugInfo.json`` and
``generatedSchema.usda`` beside ``schema.usda``. ``--check`` writes nothing and exits 1
when the committed files differ from what the schema generates (they are stale).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

SCHEMA_DIR = Path(__file__).resolve().parents[1] / "schemas" / "usdBrdf"
GENERATED = ("plugInfo.json", "generatedSchema.usda")
PLACEHOLDERS = {'"@PLUG_INFO_LIBRARY_PATH@"': '""', '"@PLUG_INFO_RESOURCE_PATH@"': '"."',
                '"@PLUG_INFO_ROOT@"': '"."'}


def generate(schema_dir: Path = SCHEMA_DIR) -> dict[str, str]:
    """The generated files' text, by name."""
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-m", "pxr.Usd.usdGenSchema", str(schema_dir / "schema.usda"), tmp],
                             capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"usdGenSchema failed:\n{out.stdout}\n{out.stderr}")
        texts = {name: (Path(tmp) / name).read_text(encoding="utf-8") for name in GENERATED}
    for old, new in PLACEHOLDERS.items():
        texts["plugInfo.json"] = texts["plugInfo.json"].replace(old, new)
    return texts


def stale(schema_dir: Path = SCHEMA_DIR) -> list[str]:
    """Names of committed generated files that differ from a fresh generation."""
    fresh = generate(schema_dir)
    return [name for name, text in fresh.items()
            if not (schema_dir / name).is_file() or (schema_dir / name).read_text(encoding="utf-8") != text]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the committed files are stale; write nothing")
    args = ap.parse_args()
    if args.check:
        names = stale()
        if names:
            print(f"stale: {', '.join(names)}; run python tools/gen_schema.py", file=sys.stderr)
            return 1
        print("schema plugin up to date")
        return 0
    for name, text in generate().items():
        (SCHEMA_DIR / name).write_text(text, encoding="utf-8")
        print(f"wrote {SCHEMA_DIR / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
