//! One mapping per Mitsuba BSDF plugin onto the vlf [`Material`]; the
//! dispatch, nesting and parameter readers are in the parent module.
//!
//! The table of these mappings, with each one's error on a test sphere
//! against Mitsuba 3, is in docs/scenes.md.

use super::super::parse::{Props, Src, Value};
use super::super::spectrum::Role;
use super::super::texture::Maps;
use super::super::{Loader, MitsubaError, Place};
use super::BsdfInfo;
use crate::scene::coat::{diffuse_fresnel, Coat};
use crate::scene::texture::TexMap;
use crate::scene::Material;
use glam::Vec3;
use roxmltree::Node;

/// Mitsuba 3's named conductors as its `scalar_rgb` variant holds them:
/// name, `eta` and `k` in linear sRGB (printed by scripts/metals_rgb.py from
/// Mitsuba 3.9.1's tables; a channel Mitsuba clamps out of gamut is 0).
#[rustfmt::skip]
const METALS: [(&str, [f32; 3], [f32; 3]); 40] = [
    ("a-C", [2.94405, 2.22714, 1.96816], [0.887465, 0.799299, 0.81529]),
    ("Ag", [0.155276, 0.116728, 0.138388], [4.82835, 3.12222, 2.1469]),
    ("Al", [1.6575, 0.880405, 0.521244], [9.22381, 6.2695, 4.837]),
    ("AlAs", [3.6053, 3.23294, 2.21632], [0.000679437, 0.0, 0.00751271]),
    ("AlSb", [0.0, 4.13937, 4.66925], [0.0, 0.0940091, 1.30057]),
    ("Au", [0.143036, 0.375307, 1.44205], [3.983, 2.38556, 1.60336]),
    ("Be", [4.18501, 3.18503, 2.78406], [3.83547, 3.01012, 2.86899]),
    ("Cr", [4.36967, 2.91651, 1.6549], [5.20655, 4.23131, 3.7547]),
    ("CsI", [2.1449, 1.70232, 1.66243], [0.0, 0.0, 0.0]),
    ("Cu", [0.201005, 0.92375, 1.10222], [3.91326, 2.45305, 2.14209]),
    ("Cu2O", [3.55177, 2.94987, 2.75188], [0.114207, 0.193897, 0.606134]),
    ("CuO", [3.24754, 2.44781, 2.21022], [0.52109, 0.570031, 0.722179]),
    ("d-C", [2.70872, 2.31883, 2.2289], [0.0, 0.0, 0.0]),
    ("Hg", [2.39894, 1.44003, 0.90957], [6.32759, 4.37192, 3.42176]),
    ("HgTe", [4.77904, 3.2312, 2.6599], [1.63161, 1.58081, 1.72929]),
    ("Ir", [3.0863, 2.08219, 1.61791], [5.59215, 4.06709, 3.26731]),
    ("K", [0.0640432, 0.0464098, 0.0381849], [2.1042, 1.34894, 0.913126]),
    ("Li", [0.265791, 0.195618, 0.220949], [3.54015, 2.31112, 1.66861]),
    ("MgO", [2.08958, 1.65072, 1.59488], [4.3327e-12, 0.0, 2.49865e-11]),
    ("Mo", [4.48397, 3.52513, 2.77631], [4.11144, 3.42083, 3.15061]),
    ("Na_palik", [0.0602694, 0.0561409, 0.0619884], [3.17927, 2.11249, 1.57904]),
    ("Nb", [3.42007, 2.79009, 2.39563], [3.44139, 2.73767, 2.57975]),
    ("Ni_palik", [2.3673, 1.66337, 1.46708], [4.49881, 3.05015, 2.34544]),
    ("Rh", [2.58579, 1.86022, 1.55426], [6.78226, 4.70299, 3.97607]),
    ("Se-e", [5.72285, 4.16574, 4.08134], [0.871136, 1.10516, 1.56532]),
    ("Se", [4.05831, 2.84294, 2.82085], [0.75405, 0.638444, 0.521808]),
    ("SiC", [3.17234, 2.52597, 2.47937], [7.53766e-07, 0.0, 1.01925e-05]),
    ("SnTe", [4.52425, 1.98164, 1.28159], [0.0, 0.0, 0.0]),
    ("Ta", [2.06272, 2.39294, 2.62793], [2.40836, 1.74149, 1.94703]),
    ("Te-e", [7.50891, 4.29643, 2.36999], [5.58393, 4.94721, 3.99759]),
    ("Te", [7.39023, 4.4821, 2.63711], [3.25602, 3.52706, 3.29205]),
    ("ThF4", [1.83071, 1.44223, 1.38765], [0.0, 0.0, 0.0]),
    ("TiC", [3.70053, 2.83742, 2.58229], [3.26564, 2.35159, 2.17279]),
    ("TiN", [1.64845, 1.15052, 1.37982], [3.36833, 1.9435, 1.10207]),
    ("TiO2-e", [3.10656, 2.51317, 2.58244], [2.97516e-05, 0.0, 0.000182698]),
    ("TiO2", [3.45661, 2.80174, 2.90517], [0.000105265, 0.0, 0.000652887]),
    ("VC", [3.65757, 2.75274, 2.53267], [3.0683, 2.19869, 1.96319]),
    ("V_palik", [4.27758, 3.51295, 2.76107], [3.4913, 2.88945, 3.11152]),
    ("VN", [2.8656, 2.11919, 1.94009], [3.03224, 2.05612, 1.61631]),
    ("W", [4.37082, 3.30025, 2.99841], [3.50064, 2.60487, 2.27323]),
];

/// Mitsuba 3's named indices of refraction (for `int_ior` and `ext_ior`).
const IORS: [(&str, f32); 23] = [
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.333),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.47),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.575),
    ("diamond", 2.419),
];

/// The `eta` and `k` (linear sRGB) of Mitsuba's named conductor `name`.
pub fn metal(name: &str) -> Option<(Vec3, Vec3)> {
    METALS
        .iter()
        .find(|(m, _, _)| *m == name)
        .map(|(_, eta, k)| (Vec3::from_array(*eta), Vec3::from_array(*k)))
}

/// Mitsuba's named index of refraction `name`.
pub fn named_ior(name: &str) -> Option<f32> {
    IORS.iter().find(|(n, _)| *n == name).map(|(_, v)| *v)
}

impl Loader<'_> {
    /// `diffuse`: Lambertian `reflectance` (exact).
    pub(super) fn diffuse_bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
    ) -> Result<BsdfInfo, MitsubaError> {
        let (kd, map) = self.reflectance_map(src, props, "reflectance", 0.5)?;
        Ok(BsdfInfo {
            material: Material::diffuse(kd),
            two_sided: false,
            maps: Maps { kd: map, ks: None },
        })
    }

    /// `conductor` and `roughconductor`: `specular_reflectance` times the
    /// exact Fresnel reflectance of the complex index `eta + i k` (given, or
    /// of a named `material`; `none`, the default, is a perfect mirror); the
    /// rough one's `alpha` is the lobe's roughness.
    pub(super) fn conductor_bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        rough: bool,
        place: &Place,
    ) -> Result<BsdfInfo, MitsubaError> {
        let (spec, spec_map) = self.reflectance_map(src, props, "specular_reflectance", 1.0)?;
        let material = props.string(src, "material")?;
        let has_eta = props.get("eta").is_some() || props.get("k").is_some();
        let coat = match (&material, has_eta) {
            (Some((name, n)), true) if name != "none" => {
                return Err(src.invalid(*n, "give either 'eta'/'k' or 'material', not both"))
            }
            (_, true) => Coat::Conductor {
                eta: self.color(src, props, "eta", 0.0, Role::Unbounded)?,
                k: self.color(src, props, "k", 1.0, Role::Unbounded)?,
            },
            (Some((name, n)), false) if name != "none" => match metal(name) {
                Some((eta, k)) => Coat::Conductor { eta, k },
                None => {
                    let names: Vec<&str> = METALS.iter().map(|m| m.0).collect();
                    return Err(src.invalid(
                        *n,
                        format!(
                            "unknown conductor material '{name}' (Mitsuba's are none, {})",
                            names.join(", ")
                        ),
                    ));
                }
            },
            _ => Coat::None,
        };
        let glossiness = match rough {
            true => self.alpha(src, props, place)?,
            false => 0.0,
        };
        Ok(BsdfInfo {
            material: Material {
                ks: spec,
                glossiness,
                coat,
                ..Material::black()
            },
            two_sided: false,
            maps: Maps {
                kd: None,
                ks: spec_map,
            },
        })
    }

    /// `plastic` and `roughplastic`: a diffuse base under a dielectric
    /// interface of index `int_ior / ext_ior` (Mitsuba 3's `plastic`; the
    /// rough one's specular lobe of roughness `alpha`, its diffuse part as
    /// the smooth one's).
    pub(super) fn plastic_bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        rough: bool,
        place: &Place,
    ) -> Result<BsdfInfo, MitsubaError> {
        let eta =
            self.ior(src, props, "int_ior", 1.49)? / self.ior(src, props, "ext_ior", 1.000_277)?;
        let coat = Coat::dielectric(eta).ok_or_else(|| MitsubaError::Invalid {
            place: place.clone(),
            message: format!("{}: relative index {eta} is not > 0", props.what),
        })?;
        let (dr, dr_map) = self.reflectance_map(src, props, "diffuse_reflectance", 0.5)?;
        let (sr, sr_map) = self.reflectance_map(src, props, "specular_reflectance", 1.0)?;
        let glossiness = match rough {
            true => self.alpha(src, props, place)?,
            false => 0.0,
        };
        // Mitsuba divides the base by 1 - Fdr_int (the light the interface
        // sends back down), or with `nonlinear` by 1 - d Fdr_int (the base's
        // repeated bounces): relative to the linear case the base is scaled by
        // (1 - Fdr_int) / (1 - d Fdr_int).
        let mut base = Vec3::ONE;
        if props.boolean(src, "nonlinear", false)? {
            let fdr_int = diffuse_fresnel(1.0 / eta);
            base = (1.0 - fdr_int) / (Vec3::ONE - dr * fdr_int);
            if dr_map.is_some() {
                self.approximate(
                    place,
                    &props.what,
                    "has a textured diffuse_reflectance with 'nonlinear' (a non-linear map of the texture)",
                    &format!("the texture scaled by {base} (the factor at its mean)"),
                )?;
            }
        }
        let Coat::Dielectric(d) = coat else {
            unreachable!("a dielectric coat");
        };
        // The base's hemispherical albedo through the interface: what the
        // view-independent propagation carries (see crate::scene::coat).
        let scale = base * (1.0 - d.fdr_ext());
        props.ignore(&["sample_visible"]);
        Ok(BsdfInfo {
            material: Material {
                kd: (dr * scale).min(Vec3::ONE),
                ks: sr,
                glossiness,
                emission: Vec3::ZERO,
                coat,
            },
            two_sided: false,
            maps: Maps {
                kd: dr_map.map(|m| m.then(scale, Vec3::ZERO)),
                ks: sr_map,
            },
        })
    }

    /// `twosided`: the nested BSDF on both sides (two different ones only
    /// approximated, by the front one).
    pub(super) fn twosided_bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
        place: &Place,
    ) -> Result<BsdfInfo, MitsubaError> {
        let inner = self.nested_bsdfs(src, props)?;
        match inner.as_slice() {
            [one] => Ok(BsdfInfo {
                two_sided: true,
                ..*one
            }),
            [front, back] => {
                if front.material != back.material || front.maps != back.maps {
                    self.approximate(
                        place,
                        &props.what,
                        "has different front and back BSDFs",
                        "the front BSDF on both sides",
                    )?;
                }
                Ok(BsdfInfo {
                    two_sided: true,
                    ..*front
                })
            }
            _ => Err(src.invalid(
                node,
                format!(
                    "twosided needs one or two nested BSDFs, found {}",
                    inner.len()
                ),
            )),
        }
    }

    /// `mask`: a constant `opacity` of 1 is the nested BSDF exactly; below 1
    /// vlf cannot let the rest through, which is approximated (the nested BSDF
    /// scaled by the opacity, the light passing through lost); a textured
    /// opacity is approximated by the nested BSDF alone.
    pub(super) fn mask_bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
        place: &Place,
    ) -> Result<BsdfInfo, MitsubaError> {
        let what = props.what.clone();
        let constant = match props.get("opacity").map(|p| &p.value) {
            None => Some(0.5),
            Some(Value::Float(f)) => Some(*f),
            Some(Value::Integer(i)) => Some(*i as f32),
            Some(Value::Color(c)) if c.x == c.y && c.y == c.z => Some(c.x),
            _ => None,
        };
        let inner = self.nested_bsdfs(src, props)?;
        let [inner] = inner.as_slice() else {
            return Err(src.invalid(
                node,
                format!("{what} needs one nested BSDF, found {}", inner.len()),
            ));
        };
        let mut info = *inner;
        match constant {
            Some(a) if !(0.0..=1.0).contains(&a) || !a.is_finite() => {
                let at = props.get("opacity").map(|p| p.node).unwrap_or(node);
                return Err(src.invalid(at, format!("mask opacity {a} is outside [0, 1]")));
            }
            Some(1.0) => {}
            Some(a) => {
                self.approximate(
                    place,
                    &what,
                    &format!("has opacity {a} (vlf cannot let light through a surface)"),
                    &format!("the nested BSDF scaled by {a}, the light passing through lost"),
                )?;
                info.material.kd *= a;
                info.material.ks *= a;
                let s = Vec3::splat(a);
                info.maps.kd = info.maps.kd.map(|m| m.then(s, Vec3::ZERO));
                info.maps.ks = info.maps.ks.map(|m| m.then(s, Vec3::ZERO));
            }
            None => {
                self.approximate(
                    place,
                    &what,
                    "has a textured opacity (vlf has no opacity maps)",
                    "the nested BSDF alone",
                )?;
                props.ignore(&["opacity"]);
            }
        }
        Ok(info)
    }

    /// `principled`: reduced, with a warning, to the closest vlf material: a
    /// diffuse `base_color (1 - metallic) (1 - spec_trans)` under a
    /// dielectric coat of Mitsuba's index (from `eta`, or from `specular`:
    /// `2 / (1 - sqrt(0.08 specular)) - 1`) where it is no metal; with
    /// metal, no coat and a specular `metallic base_color` plus the
    /// dielectric's mean reflectance; roughness `alpha = roughness^2`; the
    /// sheen, clearcoat, anisotropy and tints dropped. A textured
    /// `base_color` is read as a textured reflectance.
    pub(super) fn principled_bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        place: &Place,
    ) -> Result<BsdfInfo, MitsubaError> {
        let (base, base_map) = self.reflectance_map(src, props, "base_color", 0.5)?;
        let metallic = self.unit_scalar(src, props, "metallic", 0.0)?;
        let specular = self.unit_scalar(src, props, "specular", 0.5)?;
        let roughness = self.unit_scalar(src, props, "roughness", 0.5)?;
        let spec_trans = self.unit_scalar(src, props, "spec_trans", 0.0)?;
        let eta = match props.get("eta") {
            Some(_) => self.ior(src, props, "eta", 1.5)?,
            None => 2.0 / (1.0 - (0.08 * specular).sqrt()) - 1.0,
        };
        let coat = Coat::dielectric(eta).ok_or_else(|| MitsubaError::Invalid {
            place: place.clone(),
            message: format!("{}: index {eta} is not > 0", props.what),
        })?;
        let ignored: Vec<String> = props
            .props
            .iter()
            .map(|p| p.name.clone())
            .filter(|n| {
                !matches!(
                    n.as_str(),
                    "base_color" | "metallic" | "specular" | "roughness" | "spec_trans" | "eta"
                )
            })
            .collect();
        props.ignore_all();
        let glossiness = roughness * roughness;
        let (material, maps, how) =
            principled_reduction(base, base_map, metallic, spec_trans, coat, eta, glossiness);
        let dropped = match ignored.is_empty() {
            true => String::new(),
            false => format!("; ignored: {}", ignored.join(", ")),
        };
        self.warnings.push(format!(
            "{place}: {} is a principled (Disney) BSDF, reduced to {how}, roughness {glossiness}{dropped}",
            props.what
        ));
        Ok(BsdfInfo {
            material,
            two_sided: false,
            maps,
        })
    }

    /// A principled parameter that must lie in [0, 1].
    fn unit_scalar<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        name: &str,
        default: f32,
    ) -> Result<f32, MitsubaError> {
        let (v, n) = self.scalar(src, props, name, default)?;
        match (0.0..=1.0).contains(&v) {
            true => Ok(v),
            false => Err(src.invalid(
                n.unwrap_or(props.node),
                format!("principled '{name}' {v} is outside [0, 1]"),
            )),
        }
    }

    /// `blendbsdf`: `(1 - weight) a + weight b` channel by channel (two
    /// lobes of different roughness, or of different coats, approximated).
    pub(super) fn blend_bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
        place: &Place,
    ) -> Result<BsdfInfo, MitsubaError> {
        let what = props.what.clone();
        let w = self.scalar(src, props, "weight", 0.5)?;
        if !(0.0..=1.0).contains(&w.0) {
            return Err(src.invalid(
                w.1.unwrap_or(node),
                format!("blendbsdf weight {} is outside [0, 1]", w.0),
            ));
        }
        let w = w.0;
        let inner = self.nested_bsdfs(src, props)?;
        let [a, b] = inner.as_slice() else {
            return Err(src.invalid(
                node,
                format!(
                    "blendbsdf needs exactly two nested BSDFs, found {}",
                    inner.len()
                ),
            ));
        };
        let (a, b) = (*a, *b);
        let ka = (1.0 - w) * a.material.ks.max_element();
        let kb = w * b.material.ks.max_element();
        let glossiness = self.blend_glossiness(place, &what, (ka, kb), (&a, &b))?;
        let coat = self.blend_coat(place, &what, (ka, kb), (&a, &b))?;
        if a.two_sided != b.two_sided {
            self.approximate(
                place,
                &what,
                "blends a one-sided and a two-sided BSDF",
                "a two-sided material",
            )?;
        }
        let maps = Maps {
            kd: self.blend_maps(place, &what, w, (&a, &b), |i| (i.maps.kd, i.material.kd))?,
            ks: self.blend_maps(place, &what, w, (&a, &b), |i| (i.maps.ks, i.material.ks))?,
        };
        Ok(BsdfInfo {
            material: Material {
                kd: (1.0 - w) * a.material.kd + w * b.material.kd,
                ks: (1.0 - w) * a.material.ks + w * b.material.ks,
                glossiness,
                emission: Vec3::ZERO,
                coat,
            },
            two_sided: a.two_sided || b.two_sided,
            maps,
        })
    }

    /// The roughness of a blend of `a` and `b` whose specular parts weigh `ka` and `kb`:
    /// the one that reflects specularly, or (approximated) their weighted mean.
    fn blend_glossiness(
        &mut self,
        place: &Place,
        what: &str,
        (ka, kb): (f32, f32),
        (a, b): (&BsdfInfo, &BsdfInfo),
    ) -> Result<f32, MitsubaError> {
        Ok(
            if ka > 0.0 && kb > 0.0 && a.material.glossiness != b.material.glossiness {
                let g = (ka * a.material.glossiness + kb * b.material.glossiness) / (ka + kb);
                self.approximate(
                    place,
                    what,
                    &format!(
                        "blends two specular lobes of different roughness ({} and {})",
                        a.material.glossiness, b.material.glossiness
                    ),
                    &format!("one lobe of roughness {g}"),
                )?;
                g
            } else if kb > 0.0 {
                b.material.glossiness
            } else if ka > 0.0 {
                a.material.glossiness
            } else {
                0.0
            },
        )
    }

    /// The coat of a blend of `a` and `b` whose specular parts weigh `ka` and `kb`:
    /// the coat of the one that reflects more specularly (either, when equal).
    fn blend_coat(
        &mut self,
        place: &Place,
        what: &str,
        (ka, kb): (f32, f32),
        (a, b): (&BsdfInfo, &BsdfInfo),
    ) -> Result<Coat, MitsubaError> {
        if a.material.coat == b.material.coat {
            return Ok(a.material.coat);
        }
        let coat = if kb > ka {
            b.material.coat
        } else {
            a.material.coat
        };
        self.approximate(
            place,
            what,
            "blends BSDFs of different Fresnel coats",
            &format!("one coat on both ({coat:?})"),
        )?;
        Ok(coat)
    }

    /// `dielectric` and `thindielectric`: glass ([`Coat::Glass`]) of
    /// relative index `int_ior / ext_ior`, reflecting `specular_reflectance`
    /// times F and transmitting `specular_transmittance` times `1 - F` (exact);
    /// `roughdielectric` as smooth glass of its index (approximated, its
    /// roughness dropped). Two-sided: light crosses it both ways.
    pub(super) fn dielectric_bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        kind: &str,
        place: &Place,
    ) -> Result<BsdfInfo, MitsubaError> {
        let (int, ext) = (
            self.ior(src, props, "int_ior", 1.5046)?,
            self.ior(src, props, "ext_ior", 1.000_277)?,
        );
        if !(int.is_finite() && ext.is_finite() && int > 0.0 && ext > 0.0) {
            return Err(src.invalid(
                props.node,
                format!(
                    "{}: indices of refraction int_ior {int} and ext_ior {ext} must be > 0",
                    props.what
                ),
            ));
        }
        if kind == "roughdielectric" {
            self.approximate(
                place,
                &props.what,
                "is rough glass (vlf refracts ideally only)",
                &format!("smooth glass of index {:.4}", int / ext),
            )?;
            props.ignore_all();
        }
        let ks = self.reflectance(src, props, "specular_reflectance", 1.0)?;
        let kt = self.reflectance(src, props, "specular_transmittance", 1.0)?;
        let glass = crate::scene::coat::Glass::new(int / ext, kt, kind == "thindielectric")
            .ok_or_else(|| src.invalid(props.node, format!("{}: bad index", props.what)))?;
        Ok(BsdfInfo {
            material: Material {
                ks,
                coat: Coat::Glass(glass),
                ..Material::black()
            },
            two_sided: true,
            maps: Maps::NONE,
        })
    }
}

/// The principled BSDF reduced to a vlf material, its maps, and how (for the warning):
/// without metal, a diffuse under the dielectric `coat`; with metal, a diffuse plus a
/// specular `metallic base` and the dielectric's mean reflectance, without a coat.
fn principled_reduction(
    base: Vec3,
    base_map: Option<TexMap>,
    metallic: f32,
    spec_trans: f32,
    coat: Coat,
    eta: f32,
    glossiness: f32,
) -> (Material, Maps, String) {
    let Coat::Dielectric(d) = coat else {
        unreachable!("a dielectric coat");
    };
    let diffuse_scale = (1.0 - metallic) * (1.0 - spec_trans) * (1.0 - d.fdr_ext());
    let diffuse = base * diffuse_scale;
    // A textured base colour is read as a diffuse (and, with metal, a
    // specular) reflectance is: at each hit, its footprint's mean in
    // propagation.
    let mut maps = Maps {
        kd: base_map.map(|m| m.then(Vec3::splat(diffuse_scale), Vec3::ZERO)),
        ks: None,
    };
    if metallic == 0.0 {
        let material = Material {
            kd: diffuse,
            ks: Vec3::splat(1.0 - spec_trans),
            glossiness,
            emission: Vec3::ZERO,
            coat,
        };
        let how = format!("diffuse {diffuse} under a dielectric coat of index {eta:.3}");
        return (material, maps, how);
    }
    let dielectric = Vec3::splat((1.0 - metallic) * d.fdr_ext());
    let ks = (base * metallic + dielectric).min(Vec3::ONE - diffuse);
    maps.ks = base_map.map(|m| m.then(Vec3::splat(metallic), dielectric));
    let material = Material {
        kd: diffuse,
        ks,
        glossiness,
        ..Material::black()
    };
    let how = format!("diffuse {diffuse} plus a specular {ks} without Fresnel");
    (material, maps, how)
}
