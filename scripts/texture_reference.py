#!/usr/bin/env python3
"""The textured test scene's images and its Mitsuba 3 reference.

Writes, into tests/data/textures/:

- `floor.png` (32 x 32, 8-bit sRGB): a colour ramp, red growing to the
  right and green down the rows, with a dark cross one quarter in from the
  top-left corner, so that a flipped or mirrored read shows;
- `globe.png` (16 x 8): eight vertical bands of colour over a darker lower
  half, read with `filter_type="nearest"` on the sphere;
- `reference.exr`: `textured_box.xml` rendered by Mitsuba 3 (`scalar_rgb`,
  path tracer, 4096 samples per pixel), 96 x 96.

`textured_box.xml` (written by hand, beside them) is a box open at the
front: a checkerboard on the back wall (`to_uv` scaled by 4), `floor.png`
on an OBJ floor with `vt` coordinates, `globe.png` on a sphere, the same
checkerboard through a `<ref>` on a cube inside a `twosided` and as the
specular reflectance of a conductor blended into the right wall
(`blendbsdf`), lit by a small sphere.

Run under a Python with `mitsuba` and `numpy`:

    /tmp/fidelity-venv/bin/python scripts/texture_reference.py [SPP]

tests/textures.rs compares vlf's image of the scene with the reference.
"""

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "tests", "data", "textures")


def floor_image():
    n = 32
    img = np.zeros((n, n, 3), dtype=np.uint8)
    for row in range(n):
        for col in range(n):
            img[row, col] = (40 + 200 * col // (n - 1), 40 + 200 * row // (n - 1), 90)
    img[n // 4, :] = (20, 20, 20)
    img[:, n // 4] = (20, 20, 20)
    return img


def globe_image():
    bands = [
        (230, 60, 60), (230, 160, 40), (230, 230, 60), (80, 200, 80),
        (60, 200, 200), (70, 90, 230), (170, 80, 220), (240, 240, 240),
    ]
    img = np.zeros((8, 16, 3), dtype=np.uint8)
    for col in range(16):
        c = np.array(bands[col // 2])
        img[:4, col] = c
        img[4:, col] = c // 3
    return img


def main():
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    spp = int(sys.argv[1]) if len(sys.argv) > 1 else 4096
    mi.Bitmap(floor_image()).write(os.path.join(DATA, "floor.png"))
    mi.Bitmap(globe_image()).write(os.path.join(DATA, "globe.png"))
    scene = mi.load_file(os.path.join(DATA, "textured_box.xml"))
    image = mi.render(scene, spp=spp)
    out = os.path.join(DATA, "reference.exr")
    # Half floats: a small file, far finer than the noise at any spp.
    mi.Bitmap(image).convert(component_format=mi.Struct.Type.Float16).write(out)
    print(f"wrote {out} ({spp} spp)")


if __name__ == "__main__":
    main()
