"""Write the shipped irregular scan plans (``assets/plans/irregular_*.toml``).

Plans shaped like real gonioreflectometer logs (:mod:`usd_brdf.device.irregular`):
uneven azimuths chosen per incident direction, holes of tens of degrees of theta_o,
few incident directions, and for the isotropic coating one half of the outgoing
hemisphere only. Seeded: running it again writes the same files
(``tests/device/test_irregular.py`` checks the committed ones are current).

    python tools/make_plans.py [OUT_DIR]      # default: assets/plans
"""

from __future__ import annotations

import sys
from pathlib import Path

from usd_brdf.device.irregular import IrregularScan, irregular_plan_text

REPO = Path(__file__).resolve().parents[1]

PLANS = (
    IrregularScan(
        name="irregular_coating",
        comment="An isotropic coating as real instruments measure one: 8 incident directions in the plane "
                "phi_i = 0, 27-34 uneven azimuths per direction over the half hemisphere phi_o 180-360 deg, "
                "theta_o every 10 deg, 1-9 holes of 20-50 deg of theta_o per direction.",
        incidents=tuple((float(t), 0.0) for t in range(10, 81, 10)),
        azimuth_span=(0.0, 180.0), theta_o=(0.0, 80.0, 10.0), seed=16),
    IrregularScan(
        name="irregular_fabric",
        comment="An anisotropic fabric on a real instrument: 9 incident directions at uneven azimuths, "
                "54-66 uneven outgoing azimuths per direction over the whole hemisphere, theta_o every 2.5 deg "
                "to 85, 1-9 holes of 10-50 deg of theta_o per direction.",
        incidents=((0.0, 0.0), (25.0, 0.0), (25.0, 95.0), (25.0, 200.0), (50.0, 30.0), (50.0, 140.0),
                   (50.0, 265.0), (70.0, 0.0), (70.0, 110.0)),
        planes=(54, 66), theta_o=(0.0, 85.0, 2.5), hole_width=(10.0, 50.0), seed=17),
)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else REPO / "assets" / "plans"
    out.mkdir(parents=True, exist_ok=True)
    for spec in PLANS:
        (out / f"{spec.name}.toml").write_text(irregular_plan_text(spec))
        print(f"wrote {out / spec.name}.toml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
