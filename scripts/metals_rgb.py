#!/usr/bin/env python3
"""Mitsuba 3's named conductors in RGB, as its `scalar_rgb` variant uses them.

Mitsuba's RGB variants turn each tabulated spectral `eta` and `k` of
`resources/data/ior/*.spd` into one linear sRGB triple when a `conductor`
names a `material`; this script loads each named metal in `scalar_rgb` and
prints the triples Mitsuba holds (its `eta.value` and `k.value`), as the
Rust table `METALS` of src/mitsuba/bsdf/plugins.rs.  Also prints the named
dielectric indices (`int_ior`/`ext_ior` strings) that vlf's `IORS` table
holds (a `dielectric`'s `eta` against `ext_ior` 1).

    /tmp/fidelity-venv/bin/python scripts/metals_rgb.py
"""

import mitsuba as mi

mi.set_variant("scalar_rgb")

# Mitsuba 3's list of measured conductors (docs of the `conductor` plugin).
METALS = [
    "a-C", "Ag", "Al", "AlAs", "AlSb", "Au", "Be", "Cr", "CsI", "Cu", "Cu2O",
    "CuO", "d-C", "Hg", "HgTe", "Ir", "K", "Li", "MgO", "Mo", "Na_palik",
    "Nb", "Ni_palik", "Rh", "Se-e", "Se", "SiC", "SnTe", "Ta", "Te-e", "Te",
    "ThF4", "TiC", "TiN", "TiO2-e", "TiO2", "VC", "V_palik", "VN", "W",
]

# Mitsuba 3's named dielectric indices (docs of the `dielectric` plugin).
IORS = [
    "vacuum", "helium", "hydrogen", "air", "carbon dioxide", "water",
    "acetone", "ethanol", "carbon tetrachloride", "glycerol", "benzene",
    "silicone oil", "bromine", "water ice", "fused quartz", "pyrex",
    "acrylic glass", "polypropylene", "bk7", "sodium chloride", "amber",
    "pet", "diamond",
]


def fmt(v):
    return "[" + ", ".join(f"{x:.6}" for x in v) + "]"


def main():
    print("const METALS: [(&str, [f32; 3], [f32; 3]); %d] = [" % len(METALS))
    for name in METALS:
        b = mi.load_dict({"type": "conductor", "material": name})
        p = mi.traverse(b)
        eta, k = list(p["eta.value"]), list(p["k.value"])
        print(f'    ("{name}", {fmt(eta)}, {fmt(k)}),')
    print("];")
    print("const IORS: [(&str, f32); %d] = [" % len(IORS))
    for name in IORS:
        b = mi.load_dict({"type": "dielectric", "int_ior": name, "ext_ior": 1.0})
        n = mi.traverse(b)["eta"]
        print(f'    ("{name}", {n:.7g}),')
    print("];")


if __name__ == "__main__":
    main()
