"""Test paints for the browser tests: strongly chromatic solids with well-separated hues, so a
frame's colour tells which paint it shows. They go into the server's user catalog through
``POST /api/paints`` like any upload, so the tests do not depend on the built-in catalog's choice
of colours.

Lab values are CIELAB (D65, 10 deg) of the reflectance factor, all inside the sRGB gamut so the
display shows them unmapped. A solid has almost no flop: L* falls slightly away from the
specular, a* and b* stay put.
"""

from __future__ import annotations

import math

#: MA-T6 at 45 deg incidence (DESIGN section 2).
ASPECULAR_DEG = (-15, 15, 25, 45, 75, 110)

#: id -> (name, L*, a*, b*). Hues 33, 282, 140, 95 deg: each at least 45 deg from the others.
TEST_PAINTS = {
    "webui-red": ("Test Red", 42.0, 58.0, 38.0),
    "webui-blue": ("Test Blue", 35.0, 12.0, -58.0),
    "webui-green": ("Test Green", 55.0, -48.0, 40.0),
    "webui-yellow": ("Test Yellow", 80.0, -2.0, 70.0),
}


def hue_deg(a: float, b: float) -> float:
    """CIELAB hue angle h_ab = atan2(b*, a*) in [0, 360) (CIE 15:2004 eq. 8.14)."""
    return math.degrees(math.atan2(b, a)) % 360.0


def paint_json(paint_id: str) -> dict:
    """A valid paint file (server/paint/schema.py) for one of TEST_PAINTS."""
    name, L, a, b = TEST_PAINTS[paint_id]
    samples = []
    for asp in ASPECULAR_DEG:
        # a solid's face is a few L* brighter near the specular (the coat's lobe is in the table)
        lift = 6.0 * math.exp(-abs(asp) / 15.0)
        samples.append({"incidence": 45.0, "aspecular": float(asp), "L": round(L + lift, 2), "a": a, "b": b})
    return {
        "schema_version": 1,
        "id": paint_id,
        "name": name,
        "maker": "Clearcoat tests",
        "kind": "solid",
        "description": "Synthetic solid for the browser tests",
        "source": {"kind": "measured", "citation": "synthetic test paint (tests/webui/paints.py)"},
        "measurement": {"multi_angle": [{"instrument": "MA-T6", "samples": samples}]},
        "clearcoat": {"ior": 1.5, "gloss_20_gu": 88.0, "doi": 90.0},
    }


def bad_paint_json() -> dict:
    """A paint file the server must refuse: no measurement block, and an id with capitals."""
    doc = paint_json("webui-red")
    doc["id"] = "Bad Id"
    doc["measurement"] = {}
    return doc
