#!/usr/bin/env python3
"""Mitsuba 3's directional albedo of the smooth material mappings.

Prints, for `plastic` (diffuse_reflectance 0.5, default indices) and the
named conductors Cu and Au (`scalar_rgb`), the albedo (reflected fraction
of light arriving at cos_theta = 1, 0.5, 0.2), as Mitsuba's BSDF sampling
estimates it. tests/materials.rs holds these numbers and checks that vlf's
mapping reflects as much.

    /tmp/fidelity-venv/bin/python scripts/materials_albedo.py
"""

import math
import random

import mitsuba as mi

mi.set_variant("scalar_rgb")


def albedo(bsdf, cos, n=200):
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(math.sqrt(1 - cos * cos), 0, cos)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    total = [0.0, 0.0, 0.0]
    rng = random.Random(1)
    for i in range(n):
        for j in range(n):
            _, w = bsdf.sample(
                mi.BSDFContext(), si, rng.random(), mi.Point2f((i + 0.5) / n, (j + 0.5) / n)
            )
            for c in range(3):
                total[c] += w[c] / (n * n)
    return total


def main():
    cases = {
        "plastic": {"type": "plastic", "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}},
        "Cu": {"type": "conductor", "material": "Cu"},
        "Au": {"type": "conductor", "material": "Au"},
    }
    for name, d in cases.items():
        b = mi.load_dict(d)
        for cos in (1.0, 0.5, 0.2):
            a = albedo(b, cos)
            print(f"{name} cos {cos}: [{a[0]:.5f}, {a[1]:.5f}, {a[2]:.5f}]")


if __name__ == "__main__":
    main()
