#!/usr/bin/env python3
"""Scenes of the classes users bring, other than the public ones, with
Mitsuba 3 references: vlf is judged on scenes it has not seen, so each class
of ../shared/scenes (dense meshes, OBJ boxes without normals, closed rooms
seen from inside with a wide lens, curved mirror meshes, glossy spheres
under a small light, a thin lens close to an object) gets scenes of its own
here, generated, never tuned against.

    python3 scripts/class_scenes.py [OUT_DIR]        # default /tmp/vlf-classes
    SPP=1024 python3 scripts/class_scenes.py          # reference samples per pixel (default 1024)
    NO_REFS=1 python3 scripts/class_scenes.py         # scenes only

Writes OUT_DIR/<scene>.xml with its meshes, and OUT_DIR/refs/<scene>.exr and
.png rendered with Mitsuba 3 (`scalar_rgb`, PyPI `mitsuba`; run it with a
Python that has mitsuba, e.g. /tmp/fidelity-venv/bin/python). Then

    FIDELITY_SCENES=OUT_DIR FAST=1 python3 scripts/fidelity.py

scores vlf on them as on the public scenes (docs/fidelity.md reports both).
"""

import math
import os
import sys

WALL = '<shape type="rectangle"><transform name="to_world"><matrix value="%s"/></transform>%s</shape>'


def diffuse(r, g, b):
    return '<bsdf type="diffuse"><rgb name="reflectance" value="%g,%g,%g"/></bsdf>' % (r, g, b)


def blend(weight, kd, ks, alpha=None):
    spec = ('<bsdf type="roughconductor"><string name="material" value="none"/><float name="alpha" value="%g"/>'
            '<rgb name="specular_reflectance" value="%g,%g,%g"/></bsdf>' % ((alpha,) + ks)) if alpha else (
        '<bsdf type="conductor"><string name="material" value="none"/>'
        '<rgb name="specular_reflectance" value="%g,%g,%g"/></bsdf>' % ks)
    return ('<bsdf type="blendbsdf"><float name="weight" value="%g"/>%s%s</bsdf>'
            % (weight, diffuse(*kd), spec))


def box_walls(colors, closed):
    """The walls of [-1, 1]^3 facing inwards: floor, ceiling, back, left, right (and front if closed)."""
    mats = [
        "1 0 0 0 0 0 1 -1 0 -1 0 0 0 0 0 1",   # floor (y = -1, normal +y)
        "1 0 0 0 0 0 -1 1 0 1 0 0 0 0 0 1",    # ceiling
        "1 0 0 0 0 1 0 0 0 0 1 -1 0 0 0 1",    # back (z = -1)
        "0 0 1 -1 0 1 0 0 -1 0 0 0 0 0 0 1",   # left (x = -1)
        "0 0 -1 1 0 1 0 0 1 0 0 0 0 0 0 1",    # right (x = 1)
    ]
    if closed:
        mats.append("-1 0 0 0 0 1 0 0 0 0 -1 1 0 0 0 1")  # front (z = 1)
    return [WALL % (m, c) for m, c in zip(mats, colors)]


def sensor(origin, target, fov, aperture=None, focus=None, size=300):
    kind = "thinlens" if aperture else "perspective"
    lens = ('<float name="aperture_radius" value="%g"/><float name="focus_distance" value="%g"/>'
            % (aperture, focus)) if aperture else ""
    return ('<sensor type="%s"><float name="fov" value="%g"/>%s<transform name="to_world"><lookat origin="%s" '
            'target="%s" up="0,1,0"/></transform><sampler type="independent"><integer name="sample_count" '
            'value="64"/></sampler><film type="hdrfilm"><integer name="width" value="%d"/><integer name="height" '
            'value="%d"/><rfilter type="box"/></film></sensor>'
            % (kind, fov, lens, origin, target, size, size))


def write_obj(path, positions, faces, normals=None):
    with open(path, "w") as f:
        for p in positions:
            f.write("v %.6f %.6f %.6f\n" % p)
        if normals:
            for n in normals:
                f.write("vn %.6f %.6f %.6f\n" % n)
            for a, b, c in faces:
                f.write("f %d//%d %d//%d %d//%d\n" % (a + 1, a + 1, b + 1, b + 1, c + 1, c + 1))
        else:
            for a, b, c in faces:
                f.write("f %d %d %d\n" % (a + 1, b + 1, c + 1))


def torus(big, small, rings, segments, normals):
    pos, nrm, faces = [], [], []
    for i in range(rings):
        a = 2 * math.pi * i / rings
        for j in range(segments):
            b = 2 * math.pi * j / segments
            r = big + small * math.cos(b)
            pos.append((r * math.cos(a), small * math.sin(b), r * math.sin(a)))
            nrm.append((math.cos(b) * math.cos(a), math.sin(b), math.cos(b) * math.sin(a)))
    idx = lambda i, j: (i % rings) * segments + (j % segments)  # noqa: E731
    for i in range(rings):
        for j in range(segments):
            p, q, r, s = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            faces += [(p, s, r), (p, r, q)]
    return pos, faces, (nrm if normals else None)


def box(center, half, turn):
    """A box of 8 shared vertices (no normals: smooth normals across its edges), turned about y."""
    c, s = math.cos(turn), math.sin(turn)
    pos = []
    for i in range(8):
        x, y, z = [(half[k] if (i >> k) & 1 else -half[k]) for k in range(3)]
        pos.append((center[0] + c * x + s * z, center[1] + y, center[2] - s * x + c * z))
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    faces = []
    for a, b, cc, d in quads:
        faces += [(a, b, cc), (a, cc, d)]
    return pos, faces


def icosphere(level):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    v = [tuple(x / math.sqrt(sum(c * c for c in p)) for x in p) for p in v]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
         (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(level):
        cache = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                p = [(v[a][k] + v[b][k]) / 2 for k in range(3)]
                n = math.sqrt(sum(c * c for c in p))
                v.append(tuple(c / n for c in p))
                cache[key] = len(v) - 1
            return cache[key]
        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return v, f


def placed(points, scale, offset):
    return [tuple(offset[k] + scale * p[k] for k in range(3)) for p in points]


def scene(parts):
    return ('<scene version="3.0.0">\n<integrator type="path"><integer name="max_depth" value="-1"/></integrator>\n'
            + "\n".join(parts) + "\n</scene>\n")


def light_rect(matrix, radiance):
    return ('<shape type="rectangle"><transform name="to_world"><matrix value="%s"/></transform>%s'
            '<emitter type="area"><rgb name="radiance" value="%s"/></emitter></shape>'
            % (matrix, diffuse(0, 0, 0), radiance))


def obj_shape(name, bsdf, extra=""):
    return '<shape type="obj"><string name="filename" value="%s"/>%s%s</shape>' % (name, extra, bsdf)


def make(out):
    os.makedirs(out, exist_ok=True)
    scenes = {}
    # 1. A dense torus (given vertex normals, 120 000 triangles) and a smooth
    #    block without normals in the open box, a small spherical light.
    pos, faces, nrm = torus(0.42, 0.16, 400, 150, normals=True)
    write_obj(os.path.join(out, "dense_torus.obj"), pos, faces, nrm)
    pos, faces = box((0.0, 0.0, 0.0), (0.18, 0.28, 0.18), 0.5)
    write_obj(os.path.join(out, "block2.obj"), pos, faces)
    scenes["class_dense_torus"] = scene(
        box_walls([diffuse(.7, .7, .7), diffuse(.7, .7, .7), diffuse(.7, .7, .7), diffuse(.2, .3, .65),
                   diffuse(.65, .6, .2)], closed=False)
        + ['<shape type="sphere"><point name="center" x="-0.3" y="0.6" z="-0.5"/><float name="radius" '
           'value="0.1"/>%s<emitter type="area"><rgb name="radiance" value="12,11,9"/></emitter></shape>'
           % diffuse(0, 0, 0),
           obj_shape("dense_torus.obj", diffuse(.6, .65, .7),
                     '<transform name="to_world"><rotate x="1" angle="35"/><rotate y="1" angle="20"/>'
                     '<translate x="-0.15" y="-0.5" z="-0.35"/></transform>'),
           obj_shape("block2.obj", diffuse(.75, .7, .55),
                     '<transform name="to_world"><translate x="0.55" y="-0.72" z="0.1"/></transform>'),
           sensor("0.3,0.1,3.3", "-0.05,-0.25,-0.3", 42)])
    # 2. A closed room from a corner at fov 76: a crate without normals, a
    #    mirror torus mesh (smooth), a glossy and a partly specular sphere, a
    #    small ceiling light.
    pos, faces, _ = torus(0.24, 0.09, 64, 24, normals=False)
    write_obj(os.path.join(out, "mirror_torus.obj"), pos, faces)
    pos, faces = box((0.0, 0.0, 0.0), (0.3, 0.22, 0.25), -0.4)
    write_obj(os.path.join(out, "crate2.obj"), pos, faces)
    scenes["class_room_corner"] = scene(
        box_walls([diffuse(.72, .7, .68), diffuse(.7, .7, .7), diffuse(.6, .62, .7), diffuse(.65, .15, .1),
                   diffuse(.2, .5, .25), diffuse(.7, .7, .7)], closed=True)
        + [light_rect("0.25 0 0 0.3 0 0 -1 0.999 0 0.25 0 -0.2 0 0 0 1", "16,15,13"),
           obj_shape("crate2.obj", diffuse(.6, .55, .5),
                     '<transform name="to_world"><translate x="-0.35" y="-0.78" z="-0.4"/></transform>'),
           obj_shape("mirror_torus.obj", blend(0.9, (.8, .8, .8), (.9, .9, .9)),
                     '<transform name="to_world"><rotate x="1" angle="60"/>'
                     '<translate x="0.4" y="-0.35" z="0.0"/></transform>'),
           '<shape type="sphere"><point name="center" x="0.45" y="0.35" z="-0.55"/><float name="radius" '
           'value="0.17"/>%s</shape>' % blend(0.5, (.3, .5, .8), (.85, .85, .85), alpha=0.12),
           '<shape type="sphere"><point name="center" x="-0.5" y="-0.2" z="0.2"/><float name="radius" '
           'value="0.15"/>%s</shape>' % blend(0.5, (.8, .7, .6), (.8, .8, .8)),
           sensor("0.85,0.55,0.85", "-0.3,-0.45,-0.7", 76)])
    # 3. A mirror icosphere mesh (smooth normals computed) and a thin lens
    #    close to a sphere in the open box.
    v, f = icosphere(3)
    write_obj(os.path.join(out, "mirror_ball.obj"), placed(v, 0.25, (-0.35, -0.5, -0.4)), f)
    scenes["class_lens_mirror"] = scene(
        box_walls([diffuse(.7, .7, .7), diffuse(.7, .7, .7), diffuse(.7, .7, .7), diffuse(.63, .065, .05),
                   diffuse(.14, .45, .091)], closed=False)
        + [light_rect("0.3 0 0 0 0 0 -0.3 0.999 0 0.3 0 -0.3 0 0 0 1", "14,13,11"),
           obj_shape("mirror_ball.obj", blend(0.95, (.9, .9, .9), (.95, .95, .95))),
           '<shape type="sphere"><point name="center" x="0.35" y="-0.7" z="0.45"/><float name="radius" '
           'value="0.2"/>%s</shape>' % diffuse(.75, .6, .3),
           sensor("0.55,-0.45,0.95", "-0.25,-0.55,-0.6", 55, aperture=0.03, focus=1.5)])
    for name, xml in scenes.items():
        with open(os.path.join(out, name + ".xml"), "w") as f:
            f.write(xml)
    return sorted(scenes)


def render_refs(out, names, spp):
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    os.makedirs(os.path.join(out, "refs"), exist_ok=True)
    for name in names:
        exr = os.path.join(out, "refs", name + ".exr")
        if os.path.exists(exr):
            print("%s: exists" % exr)
            continue
        sc = mi.load_file(os.path.join(out, name + ".xml"))
        img = mi.render(sc, spp=spp)
        mi.util.write_bitmap(exr, img, write_async=False)
        mi.util.write_bitmap(os.path.join(out, "refs", name + ".png"), img, write_async=False)
        print("wrote %s (%d spp)" % (exr, spp))


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "/tmp/vlf-classes"
    names = make(out)
    print("wrote %d scenes to %s: %s" % (len(names), out, ", ".join(names)))
    if not os.environ.get("NO_REFS"):
        render_refs(out, names, int(os.environ.get("SPP", "1024")))


if __name__ == "__main__":
    main()
