#!/usr/bin/env python3
"""Makes docs/images/demo.png for the README: runs `vlf demo --stats` and puts
the three vlf eyes beside the Mitsuba 3 reference. Run from the repository root:

    python3 scripts/readme_figure.py

Needs Pillow (installed into /tmp/vlf-venv when missing)."""
import os, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.chdir(ROOT)
try:
    from PIL import Image
except ImportError:
    venv = "/tmp/vlf-venv"
    if not os.path.exists(f"{venv}/bin/python"):
        subprocess.check_call([sys.executable, "-m", "venv", venv])
    subprocess.check_call([f"{venv}/bin/pip", "install", "-q", "Pillow"])
    os.execv(f"{venv}/bin/python", [f"{venv}/bin/python"] + sys.argv)

subprocess.check_call(["cargo", "build", "--release", "--quiet"])
out = "/tmp/vlf-readme-demo"
subprocess.check_call(["./target/release/vlf", "demo", "-o", out, "--stats"])
tiles = [f"{out}/view0_{m}.png" for m in ("interpolated", "nearest", "lens")]
tiles.append("../shared/refs/paper_a_front.png")
images = [Image.open(t).convert("RGB") for t in tiles]
w, h = images[0].size
sheet = Image.new("RGB", (w * len(images), h))
for i, im in enumerate(images):
    sheet.paste(im, (i * w, 0))
os.makedirs("docs/images", exist_ok=True)
sheet.save("docs/images/demo.png")
print("wrote docs/images/demo.png (vlf interpolated | vlf nearest | vlf lens | Mitsuba 3 reference)")
