"""``python -m usd_brdf.cli``: the ``usd-brdf`` command."""

import sys

from .main import main

sys.exit(main())
