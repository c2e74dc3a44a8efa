#!/usr/bin/env python3
"""Mitsuba 3's own sRGB for a set of spectra, written to
tests/data/spectrum/reference.tsv for tests/spectrum.rs to compare vlf with.

Run it under a Python that has `mitsuba` and `colour-science` (for example
`/tmp/fidelity-venv/bin/python scripts/spectrum_reference.py`; `pip install
mitsuba colour-science` into a venv otherwise). Nothing of vlf is used here.

Each case is a property element as a scene writes it and what it is for:

- `reflectance`: the value Mitsuba's `scalar_rgb` variant gives the
  `reflectance` of a `diffuse` BSDF (read back with `mi.traverse`);
- `emission`: the value `scalar_rgb` gives the `radiance` of an `area`
  emitter;
- `blackbody`: `scalar_rgb` refuses black bodies when rendering ("not
  implemented for non-spectral modes"), so the value is what the spectral
  variant renders for them: Mitsuba's `blackbody` plugin evaluated in
  `scalar_spectral` at every 0.1 nm and integrated by Mitsuba's own
  `spectrum_list_to_srgb(bounded=False, d65=False)`; a 1x1 `scalar_spectral`
  render of a `constant` emitter with that spectrum is printed beside it as
  a check (noisy at about 0.3%).

For the sampled reflectance and emission, `colour-science` gives a second,
independent value (its own integration of the CIE 1931 observer, D65 for the
reflectance): written as `colour` rows, which the test compares more loosely
(the two integrate differently, by about 1e-3).

It also renders tests/data/spectrum/cbox_spectral.xml (a box whose walls
and light are all sampled spectra, 48 x 48) with `scalar_rgb` at 4096
samples per pixel, writes the image beside it (`cbox_spectral_reference.exr`,
for scripts/gallery.py) and its mean (a `scene` row), which
tests/spectrum.rs compares with vlf's reference path tracer on the same file.

The file also gets Mitsuba's CIE 1931 and D65 tables at every 5 nm
(`cie` rows), which the unit test in src/mitsuba/cie.rs checks vlf's table
against.
"""

import os
import sys
import warnings

warnings.filterwarnings("ignore")

import mitsuba as mi  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "data", "spectrum", "reference.tsv")

SAMPLED = ("400:0.343, 404:0.445, 408:0.551, 412:0.624, 416:0.665, 420:0.687, 424:0.708, "
           "428:0.723, 432:0.715, 436:0.71, 440:0.745, 444:0.758, 448:0.739, 452:0.767, "
           "456:0.777, 460:0.765, 464:0.751, 468:0.745, 472:0.748, 476:0.729, 480:0.745, "
           "484:0.757, 488:0.753, 492:0.75, 496:0.746, 500:0.747, 504:0.735, 508:0.732, "
           "512:0.739, 516:0.734, 520:0.725, 524:0.721, 528:0.733, 532:0.725, 536:0.732, "
           "540:0.743, 544:0.744, 548:0.748, 552:0.728, 556:0.716, 560:0.733, 564:0.726, "
           "568:0.713, 572:0.74, 576:0.754, 580:0.764, 584:0.752, 588:0.736, 592:0.734, "
           "596:0.741, 600:0.74, 604:0.732, 608:0.745, 612:0.755, 616:0.751, 620:0.744, "
           "624:0.731, 628:0.733, 632:0.744, 636:0.731, 640:0.712, 644:0.708, 648:0.729, "
           "652:0.73, 656:0.727, 660:0.707, 664:0.703, 668:0.729, 672:0.75, 676:0.76, "
           "680:0.751, 684:0.739, 688:0.724, 692:0.73, 696:0.74, 700:0.737")
RED = "400:0.05, 500:0.06, 560:0.1, 600:0.7, 650:0.8, 700:0.82"
GREEN_LINE = "510:0, 520:0.9, 530:0"
EMITTER = "380:2.0, 450:6.5, 520:4.0, 600:9.0, 700:3.0, 780:1.0"

CASES = [
    ("sampled_white_paint", "reflectance", f'<spectrum name="reflectance" value="{SAMPLED}"/>'),
    ("sampled_red", "reflectance", f'<spectrum name="reflectance" value="{RED}"/>'),
    ("sampled_out_of_gamut", "reflectance", f'<spectrum name="reflectance" value="{GREEN_LINE}"/>'),
    ("flat_sampled", "reflectance", '<spectrum name="reflectance" value="360:0.5, 830:0.5"/>'),
    ("uniform", "reflectance", '<spectrum name="reflectance" value="0.5"/>'),
    ("uniform_emitter", "emission", '<spectrum name="radiance" value="2.5"/>'),
    ("sampled_emitter", "emission", f'<spectrum name="radiance" value="{EMITTER}"/>'),
    ("rgb_emitter", "emission", '<rgb name="radiance" value="1, 2, 3"/>'),
    ("blackbody_2700", "blackbody", 2700.0),
    ("blackbody_6500", "blackbody", 6500.0),
]


def reflectance(fragment):
    mi.set_variant("scalar_rgb")
    bsdf = mi.load_string(f'<bsdf version="3.0.0" type="diffuse">{fragment}</bsdf>')
    v = mi.traverse(bsdf)["reflectance.value"]
    return [float(v[i]) for i in range(3)] if hasattr(v, "__len__") and len(v) == 3 else [float(v)] * 3


def emission(fragment):
    mi.set_variant("scalar_rgb")
    scene = mi.load_string(
        f'<scene version="3.0.0"><shape type="rectangle"><emitter type="area">{fragment}</emitter></shape></scene>')
    params = mi.traverse(scene)
    (key,) = [k for k in params.keys() if k.endswith("emitter.radiance.value")]
    v = params[key]
    return [float(v[i]) for i in range(3)]


def blackbody(temperature):
    mi.set_variant("scalar_spectral")
    bb = mi.load_dict({"type": "blackbody", "temperature": temperature})
    wavelengths = np.arange(360.0, 830.0001, 0.1)
    values = []
    for w in wavelengths:
        si = mi.SurfaceInteraction3f()
        si.wavelengths = mi.Spectrum([w] * 4)
        values.append(float(bb.eval(si)[0]))
    rgb = mi.spectrum_list_to_srgb(list(wavelengths), values, bounded=False, d65=False)
    scene = mi.load_string(f'''<scene version="3.0.0"><integrator type="path"/>
        <emitter type="constant"><spectrum type="blackbody" name="radiance">
        <float name="temperature" value="{temperature}"/></spectrum></emitter>
        <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="1"/>
        <integer name="height" value="1"/><rfilter type="box"/></film></sensor></scene>''')
    img = np.array(mi.render(scene, spp=65536)).reshape(-1)[:3]
    print(f"  blackbody {temperature} K: integrated {[float(c) for c in rgb]}, "
          f"scalar_spectral render {list(map(float, img))}")
    return [float(rgb[i]) for i in range(3)]


def colour_check(name, kind, fragment):
    """colour-science's sRGB of a sampled case, or None."""
    import colour

    text = fragment.split('value="')[1].split('"')[0]
    if ":" not in text:
        return None
    pairs = [p.split(":") for p in text.replace(",", " ").split()]
    w = np.array([float(a) for a, _ in pairs])
    v = np.array([float(b) for _, b in pairs])
    grid = np.arange(360, 831, 1)
    # Linear between the samples, zero outside them (as Mitsuba reads them).
    values = np.where((grid >= w[0]) & (grid <= w[-1]), np.interp(grid, w, v), 0.0)
    shape = colour.SpectralShape(360, 830, 1)
    sd = colour.SpectralDistribution(dict(zip(grid.astype(float), values)), name=name)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    if kind == "reflectance":
        d65 = colour.SDS_ILLUMINANTS["D65"]
        # colour's D65 ends at 780 nm; the CIE table's last rows hold the rest.
        tail = {785: 63.8434, 790: 64.304, 795: 61.8779, 800: 59.4519, 805: 55.7054,
                810: 51.959, 815: 54.6998, 820: 57.4406, 825: 58.8765, 830: 60.3125}
        nodes = {float(x): (d65[x] if x <= 780 else tail[x]) for x in range(360, 831, 5)}
        xs = np.array(sorted(nodes))
        illuminant = colour.SpectralDistribution(
            dict(zip(grid.astype(float), np.interp(grid, xs, [nodes[x] for x in xs]))), name="D65")
        xyz = colour.sd_to_XYZ(sd, cmfs, illuminant, method="Integration") / 100.0
    else:
        xyz = colour.sd_to_XYZ(sd, cmfs, k=1.0 / float(np.sum(cmfs.values[:, 1])), method="Integration")
    rgb = colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False)
    if kind == "reflectance":
        rgb = np.clip(rgb, 0.0, 1.0)
    else:
        rgb = np.maximum(rgb, 0.0)
    return [float(c) for c in rgb]


def main():
    rows = [f"# written by scripts/spectrum_reference.py with mitsuba {mi.__version__}"]
    for name, kind, what in CASES:
        if kind == "reflectance":
            rgb = reflectance(what)
            fragment = what
        elif kind == "emission":
            rgb = emission(what)
            fragment = what
        else:
            rgb = blackbody(what)
            fragment = (f'<spectrum type="blackbody" name="radiance">'
                        f'<float name="temperature" value="{what}"/></spectrum>')
            kind = "emission"
        print(f"{name}: {rgb}")
        rows.append("\t".join(["mitsuba", name, kind, fragment, " ".join(f"{c:.9g}" for c in rgb)]))
        if fragment.startswith("<spectrum name"):
            try:
                c = colour_check(name, kind, fragment)
            except ImportError:
                c = None
            if c is not None:
                print(f"  colour-science: {c}")
                rows.append("\t".join(["colour", name, kind, fragment, " ".join(f"{x:.9g}" for x in c)]))
    mi.set_variant("scalar_rgb")
    scene_file = os.path.join(HERE, "..", "tests", "data", "spectrum", "cbox_spectral.xml")
    rendered = mi.render(mi.load_file(scene_file), spp=4096)
    # The image itself, for scripts/gallery.py (half floats: far finer than the noise).
    mi.Bitmap(rendered).convert(component_format=mi.Struct.Type.Float16).write(
        scene_file[:-4] + "_reference.exr")
    image = np.array(rendered)[:, :, :3]
    mean = image.reshape(-1, 3).mean(0)
    print(f"cbox_spectral.xml: mean {list(map(float, mean))}")
    rows.append("\t".join(["scene", "cbox_spectral.xml", " ".join(f"{c:.9g}" for c in mean)]))
    for i in range(95):
        w = 360.0 + 5.0 * i
        x, y, z = mi.cie1931_xyz(w)
        d = mi.cie_d65(w) * 98.99741751876255
        rows.append("\t".join(["cie", f"{w:g}", f"{x:.9g} {y:.9g} {z:.9g} {d:.9g}"]))
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        f.write("\n".join(rows) + "\n")
    print(f"wrote {os.path.normpath(OUT)}")


if __name__ == "__main__":
    sys.exit(main())
