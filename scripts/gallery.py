#!/usr/bin/env python3
"""The scene features' gallery: each feature's test scene, vlf beside Mitsuba.

For every test scene under tests/data/ that has a Mitsuba 3 reference beside
it (`NAME.xml` with `NAME_reference.exr`, or a folder's one scene with
`reference.exr`), builds a vlf field (n = 150, m = 10 unless -n/-m say
otherwise), renders its first view with the default settings, scores it
against the reference with ../shared/tools/fidelity.py's measures (mean
FLIP, relMSE) and writes:

- docs/images/gallery.png: one row per scene, Mitsuba on the left, vlf on
  the right, the scene's name and FLIP under each pair;
- docs/gallery.md: the table of scenes, what each shows (the comment at the
  top of its XML), FLIP and relMSE, with the command that made it.

The references come from scripts/texture_reference.py,
scripts/lights_reference.py, scripts/materials_reference.py and
scripts/glass_reference.py. Run under a
Python with numpy, imageio, OpenEXR, flip-evaluator and Pillow (the venv of
../shared/tools/README.md), from the repository root:

    /tmp/fidelity-venv/bin/python scripts/gallery.py [-n N] [-m M]
"""

import argparse
import glob
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(ROOT, "..", "shared", "tools"))
from fidelity import linear, srgb  # noqa: E402
import flip_evaluator as flip  # noqa: E402

sys.path.insert(0, HERE)
from script_common import error_line  # noqa: E402


def scenes():
    """(name, xml, reference) of every test scene with a reference."""
    found = []
    for xml in sorted(glob.glob(os.path.join(ROOT, "tests", "data", "*", "*.xml"))):
        base = xml[:-4]
        folder = os.path.dirname(xml)
        for ref in (base + "_reference.exr", base + "_ref.exr"):
            if os.path.exists(ref):
                found.append((os.path.basename(base), xml, ref))
                break
        else:
            single = os.path.join(folder, "reference.exr")
            if os.path.exists(single) and len(glob.glob(os.path.join(folder, "*.xml"))) == 1:
                found.append((os.path.basename(base), xml, single))
    return found


def describe(xml):
    """The first comment of a scene file, on one line; else the BSDF and
    emitter plugins it uses."""
    text = open(xml).read()
    m = re.search(r"<!--(.*?)-->", text, re.S)
    if m:
        return " ".join(m.group(1).split())
    kinds = []
    for tag, kind in re.findall(r"<(bsdf|emitter) type=\"([a-z_]+)\"", text):
        if (tag, kind) not in kinds:
            kinds.append((tag, kind))
    return "uses " + ", ".join(f"`{k}` {t}" for t, k in kinds)


def run(cmd):
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: {error_line(out.stdout + out.stderr, out.returncode)}")


def score(ref, test):
    r, t = linear(ref), linear(test)
    relmse = float(np.mean((r - t) ** 2 / (r ** 2 + 0.01)))
    _, mean, _ = flip.evaluate(srgb(r).astype(np.float32), srgb(t).astype(np.float32), "LDR")
    return float(mean), relmse, srgb(r), srgb(t)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-n", type=int, default=150)
    ap.add_argument("-m", type=int, default=10)
    args = ap.parse_args()
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    vlf = os.path.join(ROOT, "target", "release", "vlf")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, xml, ref in scenes():
            field = os.path.join(tmp, name + ".vlf")
            image = os.path.join(tmp, name + ".exr")
            run([vlf, "build", xml, "-n", str(args.n), "-m", str(args.m), "-o", field])
            run([vlf, "render", field, "-o", image])
            f, rel, a, b = score(ref, image)
            print(f"{name}: FLIP {f:.4f} relMSE {rel:.5f}")
            rows.append((name, xml, f, rel, a, b))
    from PIL import Image, ImageDraw

    cell, label = 192, 18
    sheet = Image.new("RGB", (2 * cell, len(rows) * (cell + label)), "white")
    draw = ImageDraw.Draw(sheet)
    for i, (name, _, f, _, a, b) in enumerate(rows):
        y = i * (cell + label)
        for j, img in enumerate((a, b)):
            tile = Image.fromarray((np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8))
            sheet.paste(tile.resize((cell, cell), Image.NEAREST), (j * cell, y))
        draw.text((4, y + cell + 3), f"{name}: Mitsuba | vlf, FLIP {f:.3f}", fill="black")
    out_png = os.path.join(ROOT, "docs", "images", "gallery.png")
    sheet.save(out_png)
    lines = [
        "# Gallery: each scene feature, vlf beside Mitsuba 3",
        "",
        "Made by `/tmp/fidelity-venv/bin/python scripts/gallery.py"
        + ("" if (args.n, args.m) == (150, 10) else f" -n {args.n} -m {args.m}")
        + f"` (fields at n = {args.n}, m = {args.m}, the default eye; every test scene",
        "under `tests/data/` with a Mitsuba 3 reference beside it). Left: Mitsuba 3",
        "(`scalar_rgb`, path tracer); right: vlf.",
        "",
        "![gallery](images/gallery.png)",
        "",
        "| scene | what it shows | FLIP | relMSE |",
        "|---|---|---|---|",
    ]
    for name, xml, f, rel, _, _ in rows:
        rel_xml = os.path.relpath(xml, ROOT)
        lines.append(f"| [`{name}`](../{rel_xml}) | {describe(xml)} | {f:.4f} | {rel:.5f} |")
    with open(os.path.join(ROOT, "docs", "gallery.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"wrote {out_png} and docs/gallery.md")


if __name__ == "__main__":
    main()
