#!/usr/bin/env python3
"""Thin-lens test scenes of the class of meshes_lens and near_lens, not
public and not tuned on (docs/performance.md, "Thin lens"):

- lens_edge: a dark board near the lens whose edge crosses a bright
  emitting panel on the back wall, in focus at the wall, aperture 0.08
  (partial occlusion: the lens sees the panel behind the board's edge);
- lens_far: focused at 0.9, spheres far behind the plane in focus, a small
  one in it, aperture 0.06.

Usage: scripts/lens_scenes.py OUTDIR [--refs]  (--refs renders Mitsuba 3
references at 512 spp with the venv's mitsuba, scalar_rgb)."""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
WALLS_FROM = os.path.join(HERE, "..", "..", "shared", "scenes", "near_lens.xml")

LIGHT = ('<shape type="sphere"><point name="center" x="0" y="0.7" z="-0.3"/>'
         '<float name="radius" value="0.1"/><bsdf type="diffuse"><rgb name="reflectance" value="0,0,0"/></bsdf>'
         '<emitter type="area"><rgb name="radiance" value="12,11,9.5"/></emitter></shape>')


def sensor(origin, target, fov, aperture, focus):
    return (f'<sensor type="thinlens"><float name="fov" value="{fov}"/>'
            f'<float name="aperture_radius" value="{aperture}"/><float name="focus_distance" value="{focus}"/>'
            f'<transform name="to_world"><lookat origin="{origin}" target="{target}" up="0,1,0"/></transform>'
            '<sampler type="independent"><integer name="sample_count" value="512"/></sampler>'
            '<film type="hdrfilm"><integer name="width" value="300"/><integer name="height" value="300"/>'
            '<rfilter type="box"/></film></sensor>')


def sphere(c, r, bsdf):
    x, y, z = c
    return (f'<shape type="sphere"><point name="center" x="{x}" y="{y}" z="{z}"/>'
            f'<float name="radius" value="{r}"/>{bsdf}</shape>')


def diffuse(rgb):
    return f'<bsdf type="diffuse"><rgb name="reflectance" value="{rgb}"/></bsdf>'


def scenes():
    # The integrator and the five walls of near_lens's box.
    walls = "\n".join(open(WALLS_FROM).read().splitlines()[1:7])
    panel = ('<shape type="rectangle"><transform name="to_world"><scale x="0.45" y="0.35"/>'
             '<translate x="0.1" y="0.05" z="-0.98"/></transform>' + diffuse("0,0,0") +
             '<emitter type="area"><rgb name="radiance" value="2.5,2.5,2.2"/></emitter></shape>')
    board = ('<shape type="rectangle"><transform name="to_world"><scale x="0.3" y="0.6"/>'
             '<translate x="-0.22" y="-0.1" z="0.35"/></transform>' + diffuse("0.15,0.2,0.5") + '</shape>')
    edge = [LIGHT, panel, board, sphere((0.4, -0.7, -0.4), 0.25, diffuse("0.8,0.6,0.2")),
            sensor("0.05,0,1.0", "0.05,0,-1", 55, 0.08, 1.95)]
    glossy = ('<bsdf type="blendbsdf"><float name="weight" value="0.6"/>' + diffuse("0.8,0.3,0.3") +
              '<bsdf type="conductor"><string name="material" value="none"/>'
              '<rgb name="specular_reflectance" value="0.85,0.85,0.85"/></bsdf></bsdf>')
    far = [LIGHT, sphere((-0.5, -0.7, -0.7), 0.3, diffuse("0.2,0.7,0.3")),
           sphere((0.45, -0.6, -0.6), 0.35, glossy), sphere((0.1, -0.35, 0.35), 0.08, diffuse("0.9,0.9,0.2")),
           sensor("0.1,-0.1,1.2", "0,-0.35,0", 50, 0.06, 0.9)]
    wrap = lambda parts: '<scene version="3.0.0">\n' + walls + "\n" + "\n".join(parts) + "\n</scene>\n"
    return {"lens_edge": wrap(edge), "lens_far": wrap(far)}


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    for name, xml in scenes().items():
        with open(os.path.join(out, name + ".xml"), "w") as f:
            f.write(xml)
        print("wrote", os.path.join(out, name + ".xml"))
    if "--refs" in sys.argv:
        import mitsuba as mi
        mi.set_variant("scalar_rgb")
        for name in scenes():
            path = os.path.join(out, name)
            mi.util.write_bitmap(path + ".exr", mi.render(mi.load_file(path + ".xml"), spp=512))
            print("wrote", path + ".exr")


if __name__ == "__main__":
    main()
