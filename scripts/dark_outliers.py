#!/usr/bin/env python3
"""Counts dark outlier pixels in images: pixels under half the median of
their 3 x 3 neighbourhood where that median is not dark (sum of sRGB
channels over 60). These are where the interpolated eye found no surface,
or the wrong one, e.g. the dashes along wall corners. Needs numpy and
Pillow (or imageio).

    python3 scripts/dark_outliers.py IMAGE.png [IMAGE.png ...]

Prints per image the count and the first pixels (x, y).
"""

import sys

import numpy as np


def read(path):
    try:
        from PIL import Image
        return np.asarray(Image.open(path).convert("RGB")).astype(np.int64)
    except ImportError:
        import imageio.v3 as iio
        return np.asarray(iio.imread(path))[..., :3].astype(np.int64)


def dark_outliers(img):
    g = img.sum(axis=2)
    p = np.pad(g, 1, mode="edge")
    h, w = g.shape
    stack = np.stack([p[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)], axis=-1)
    med = np.median(stack, axis=-1)
    ys, xs = np.nonzero((g < 0.5 * med) & (med > 60))
    return list(zip(xs.tolist(), ys.tolist()))


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    for path in sys.argv[1:]:
        try:
            pts = dark_outliers(read(path))
        except (OSError, ValueError) as e:
            sys.exit("%s: %s" % (path, e))
        print("%s: %d dark outlier pixels %s" % (path, len(pts), pts[:12]))


if __name__ == "__main__":
    main()
