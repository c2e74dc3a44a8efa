#!/usr/bin/env python3
"""The glass test scene's Mitsuba 3 reference.

Renders `tests/data/glass/glass_box.xml` (the paper's box lit by a small
ceiling light: a smooth `dielectric` sphere throwing a caustic, a diffuse
sphere seen through it, a `thindielectric` pane) with Mitsuba 3
(`scalar_rgb`, path tracer, SPP samples per pixel, default 8192: the
caustic's light reaches the walls through paths a path tracer finds
rarely, so it needs more samples than the other references), 96 x 96, into
`tests/data/glass/glass_box_reference.exr`. Run under a Python with
`mitsuba`:

    /tmp/fidelity-venv/bin/python scripts/glass_reference.py [SPP]

tests/glass.rs compares vlf's image of the scene with the reference.
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "tests", "data", "glass")
sys.path.insert(0, HERE)
from script_common import render_references  # noqa: E402


def main():
    spp = int(sys.argv[1]) if len(sys.argv) > 1 else 8192
    render_references(DATA, ["glass_box"], spp)


if __name__ == "__main__":
    main()
