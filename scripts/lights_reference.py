#!/usr/bin/env python3
"""The light test scenes' environment map and their Mitsuba 3 references.

Writes, into tests/data/lights/:

- `sky.exr` (64 x 32, linear, equirectangular as Mitsuba's envmap reads
  it): a sky brightening towards the horizon, a darker brown ground, and a
  sun of radiance 400 a few texels across, 35 degrees above the horizon;
- `lamps_box_reference.exr`, `sky_reference.exr`, `sun_reference.exr`: `lamps_box.xml` (a point and a
  spot light in the paper's box), `sky.xml` (the map around an open scene)
  and `sun.xml` (a constant sky and a directional sun) rendered by Mitsuba
  3 (`scalar_rgb`, path tracer, SPP samples per pixel, default 2048), 96 x 96.

The scenes are written by hand beside them. Run under a Python with
`mitsuba` and `numpy`:

    /tmp/fidelity-venv/bin/python scripts/lights_reference.py [SPP]

tests/lights.rs compares vlf's images of the scenes with the references.
"""

import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from script_common import render_references  # noqa: E402

DATA = os.path.join(HERE, "..", "tests", "data", "lights")


def sky_image(width=64, height=32):
    img = np.zeros((height, width, 3), dtype=np.float32)
    sun_theta, sun_phi = math.radians(90 - 35), math.radians(120)
    sun = np.array([
        math.sin(sun_theta) * math.sin(sun_phi),
        math.cos(sun_theta),
        -math.sin(sun_theta) * math.cos(sun_phi),
    ])
    for row in range(height):
        # Mitsuba puts row 0 on the top pole and the last row on the bottom one.
        theta = math.pi * row / (height - 1)
        for col in range(width):
            phi = 2 * math.pi * (col + 0.5) / width
            d = np.array([
                math.sin(theta) * math.sin(phi),
                math.cos(theta),
                -math.sin(theta) * math.cos(phi),
            ])
            if d[1] >= 0:
                horizon = 1 - d[1]
                img[row, col] = (0.25 + 0.5 * horizon, 0.4 + 0.45 * horizon, 0.9 + 0.2 * horizon)
            else:
                img[row, col] = (0.12, 0.09, 0.06)
            if np.dot(d, sun) > math.cos(math.radians(6)):
                img[row, col] = (400.0, 380.0, 340.0)
    return img


def main():
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    spp = int(sys.argv[1]) if len(sys.argv) > 1 else 2048
    mi.Bitmap(sky_image()).write(os.path.join(DATA, "sky.exr"))
    render_references(DATA, ["lamps_box", "sky", "sun"], spp)


if __name__ == "__main__":
    main()
