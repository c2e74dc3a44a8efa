#!/usr/bin/env python3
"""The material test spheres: vlf against Mitsuba 3, one FLIP per material.

Writes tests/data/materials/<name>.xml, one scene per mapped BSDF: the
paper's box (white floor, ceiling and back wall, red left wall, green right
wall, diffuse), lit by a small sphere under the ceiling, with one sphere of
the material under test in the middle. Then, into a work folder (default
/tmp/vlf-materials), for each scene: a Mitsuba 3 reference (`scalar_rgb`,
path tracer, SPP samples per pixel, 128 x 128), a vlf field
(`vlf build SCENE -n 150 -m 10`, without --approximate) and its image
(`vlf render`), scored by ../shared/tools/fidelity.py. Prints one Markdown
table row per material (the table of docs/scenes.md). The references of
the scenes in TEST_REFERENCES are also written, in half floats, to
tests/data/materials/<name>_ref.exr, which tests/materials.rs compares
vlf's images with (the committed ones are 2048 spp).

    /tmp/fidelity-venv/bin/python scripts/materials_reference.py [SPP] [WORK] [NAME ...]

Run from the repository root after `cargo build --release`.
"""

import os
import subprocess
import sys
import time

from script_common import error_line

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
DATA = os.path.join(ROOT, "tests", "data", "materials")
FIDELITY = os.path.join(ROOT, "..", "shared", "tools", "fidelity.py")
VLF = os.path.join(ROOT, "target", "release", "vlf")

# name -> (the sphere's <bsdf>, what the row says)
MATERIALS = {
    "diffuse": (
        '<bsdf type="diffuse"><rgb name="reflectance" value="0.1,0.25,0.7"/></bsdf>',
        "`diffuse` (the baseline: no coat)",
    ),
    "plastic": (
        '<bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.1,0.25,0.7"/></bsdf>',
        "`plastic`, blue base, default indices (1.49 / air)",
    ),
    "roughplastic": (
        '<bsdf type="roughplastic"><rgb name="diffuse_reflectance" value="0.7,0.15,0.1"/>'
        '<float name="alpha" value="0.2"/><string name="int_ior" value="bk7"/></bsdf>',
        "`roughplastic`, red base, `alpha` 0.2, `int_ior` bk7",
    ),
    "conductor_cu": (
        '<bsdf type="conductor"><string name="material" value="Cu"/></bsdf>',
        "`conductor`, `material` Cu",
    ),
    "conductor_eta_k": (
        '<bsdf type="conductor"><rgb name="eta" value="0.2,0.9,1.1"/>'
        '<rgb name="k" value="3.9,2.45,2.14"/></bsdf>',
        "`conductor`, `eta` and `k` given",
    ),
    "roughconductor_au": (
        '<bsdf type="roughconductor"><string name="material" value="Au"/>'
        '<float name="alpha" value="0.15"/></bsdf>',
        "`roughconductor`, `material` Au, `alpha` 0.15",
    ),
    "twosided_plastic": (
        '<bsdf type="twosided"><bsdf type="plastic">'
        '<rgb name="diffuse_reflectance" value="0.6,0.6,0.2"/></bsdf></bsdf>',
        "`twosided` around a yellow `plastic`",
    ),
    "mask": (
        '<bsdf type="mask"><float name="opacity" value="1"/>'
        '<bsdf type="diffuse"><rgb name="reflectance" value="0.2,0.6,0.6"/></bsdf></bsdf>',
        "`mask`, constant `opacity` 1, around a `diffuse`",
    ),
    "principled": (
        '<bsdf type="principled"><rgb name="base_color" value="0.2,0.5,0.2"/>'
        '<float name="roughness" value="0.4"/></bsdf>',
        "`principled`, green, `roughness` 0.4 (reduced, with a warning)",
    ),
}

# The references tests/materials.rs reads.
TEST_REFERENCES = ["plastic", "conductor_cu", "roughconductor_au"]

WALLS = """\
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 1 -1 0 -1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 -1 1 0 1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 -1 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 1 -1 0 1 0 0 -1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.63,0.065,0.05"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 -1 1 0 1 0 0 1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.14,0.45,0.091"/></bsdf></shape>
<shape type="sphere"><point name="center" x="0" y="0.7" z="-0.2"/><float name="radius" value="0.12"/><bsdf type="diffuse"><rgb name="reflectance" value="0,0,0"/></bsdf><emitter type="area"><rgb name="radiance" value="9,8.3,7.2"/></emitter></shape>
"""

SENSOR = """\
<sensor type="perspective"><float name="fov" value="40"/><transform name="to_world"><lookat origin="0,0,3.4" target="0,0,-0.2" up="0,1,0"/></transform><sampler type="independent"><integer name="sample_count" value="256"/></sampler><film type="hdrfilm"><integer name="width" value="128"/><integer name="height" value="128"/><rfilter type="box"/></film></sensor>
"""


def scene_xml(bsdf):
    return (
        '<scene version="3.0.0">\n'
        '<integrator type="path"><integer name="max_depth" value="-1"/></integrator>\n'
        + WALLS
        + '<shape type="sphere"><point name="center" x="0" y="-0.45" z="-0.2"/>'
        '<float name="radius" value="0.5"/>' + bsdf + "</shape>\n"
        + SENSOR
        + "</scene>\n"
    )


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {error_line(p.stdout + p.stderr, p.returncode)}")
    return p.stdout + p.stderr


def main():
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    spp = int(sys.argv[1]) if len(sys.argv) > 1 else 512
    work = sys.argv[2] if len(sys.argv) > 2 else "/tmp/vlf-materials"
    names = sys.argv[3:] or list(MATERIALS)
    os.makedirs(DATA, exist_ok=True)
    os.makedirs(work, exist_ok=True)
    rows = []
    for name in names:
        bsdf, what = MATERIALS[name]
        xml = os.path.join(DATA, name + ".xml")
        with open(xml, "w") as f:
            f.write(scene_xml(bsdf))
        ref = os.path.join(work, name + "_ref.exr")
        if not os.path.exists(ref):
            t = time.time()
            image = mi.render(mi.load_file(xml), spp=spp)
            mi.Bitmap(image).write(ref)
            print(f"{name}: Mitsuba {spp} spp in {time.time() - t:.1f} s", file=sys.stderr)
        if name in TEST_REFERENCES:
            # Half floats: a small file, far finer than the noise.
            half = mi.Bitmap(ref).convert(component_format=mi.Struct.Type.Float16)
            half.write(os.path.join(DATA, name + "_ref.exr"))
        field = os.path.join(work, name + ".vlf")
        out = os.path.join(work, name + ".exr")
        t = time.time()
        log = run([VLF, "build", xml, "-n", "150", "-m", "10", "-o", field])
        warned = [l for l in log.splitlines() if "warning" in l.lower()]
        run([VLF, "render", field, "-o", out])
        seconds = time.time() - t
        last = run([sys.executable, FIDELITY, ref, out]).strip().splitlines()[-1]
        scores = dict(kv.split("=") for kv in last.split())
        rows.append((name, what, scores, seconds, warned))
        print(f"{name}: {last} ({seconds:.1f} s){' warned' if warned else ''}", file=sys.stderr)
    print("| test sphere | scene | FLIP | relMSE |")
    print("|---|---|---|---|")
    for name, what, scores, _, _ in rows:
        print(
            f"| {what} | `tests/data/materials/{name}.xml` | {float(scores['flip']):.3f} "
            f"| {float(scores['relmse']):.4f} |"
        )


if __name__ == "__main__":
    main()
