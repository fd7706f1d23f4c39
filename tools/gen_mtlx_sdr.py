"""Write the Sdr definitions of the MaterialX nodes the mtlx context authors
(``schemas/usdBrdf/shaders/materialx/ND_*.usda``) from the ``materialx`` package's data
library (:mod:`usd_brdf.usd.sdr_mtlx`). Run after a MaterialX upgrade:
``.venv/bin/python tools/gen_mtlx_sdr.py``; tests/usd/test_sdr_mtlx.py checks they match."""

from __future__ import annotations

import sys

from usd_brdf.usd import plugin_dir
from usd_brdf.usd.sdr_mtlx import definitions_dir, write_definitions


def main() -> int:
    for path in write_definitions(definitions_dir(plugin_dir())):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
