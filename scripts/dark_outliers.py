#!/usr/bin/env python3
"""Counts dark outlier pixels in images: pixels under half the median of
their 3 x 3 neighbourhood where that median is not dark (sum of sRGB
channels over 60). These are where the interpolated eye found no surface,
or the wrong one, e.g. the dashes along wall corners. Needs numpy and
Pillow (or imageio).

    python3 scripts/dark_outliers.py IMAGE.png [IMAGE.png ...]
    python3 scripts/dark_outliers.py --reference REF.png IMAGE.png [...]

Prints per image the count and the first pixels (x, y). With
--reference, counts instead the pixels under half the reference's 3 x 3
median where that is not dark (what docs/fidelity.md reports).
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


def median3(g):
    """The median of each pixel's 3 x 3 neighbourhood (edges repeated)."""
    p = np.pad(g, 1, mode="edge")
    h, w = g.shape
    stack = np.stack([p[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)], axis=-1)
    return np.median(stack, axis=-1)


def darker_than_half(g, med):
    """Pixels (x, y) of `g` under half of `med` where `med` is not dark."""
    ys, xs = np.nonzero((g < 0.5 * med) & (med > 60))
    return list(zip(xs.tolist(), ys.tolist()))


def dark_outliers(img):
    g = img.sum(axis=2)
    return darker_than_half(g, median3(g))


def dark_against(reference, img):
    """Pixels of `img` under half the 3 x 3 median of `reference` (same
    size, sRGB) where that median is not dark: black speckles and dark
    dashes where the reference is lit (the median keeps the reference's
    path-tracing noise from counting)."""
    return darker_than_half(img.sum(axis=2), median3(reference.sum(axis=2)))


def main():
    args = sys.argv[1:]
    if len(args) >= 2 and args[0] == "--reference":
        try:
            reference = read(args[1])
            for path in args[2:]:
                pts = dark_against(reference, read(path))
                print("%s: %d dark outlier pixels against %s %s" % (path, len(pts), args[1], pts[:12]))
        except (OSError, ValueError) as e:
            sys.exit("%s" % e)
        return
    if not args:
        sys.exit(__doc__)
    for path in args:
        try:
            pts = dark_outliers(read(path))
        except (OSError, ValueError) as e:
            sys.exit("%s: %s" % (path, e))
        print("%s: %d dark outlier pixels %s" % (path, len(pts), pts[:12]))


if __name__ == "__main__":
    main()
