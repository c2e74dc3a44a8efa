//! Mitsuba BSDFs, textures and colour parameters mapped onto the vlf
//! [`Material`]; see the table in the parent module's documentation.
//!
//! Only materials: geometry and sensors are handled in the parent module.

use super::parse::{Params, Props, Src, Value};
use super::spectrum::{Role, Spectrum};
use super::texture::Maps;
use super::{Loader, MitsubaError, Named, Place};
use crate::scene::Material;
use glam::Vec3;
use roxmltree::Node;

/// A mapped BSDF: the vlf material (no emission yet) and whether it is two-sided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BsdfInfo {
    pub material: Material,
    pub two_sided: bool,
    /// The channels that read a texture (their means are in `material`).
    pub maps: Maps,
}

/// Normal-incidence reflectance of Mitsuba's named conductors (linear RGB, approximate).
const METALS: [(&str, [f32; 3]); 8] = [
    ("Ag", [0.972, 0.960, 0.915]),
    ("Al", [0.913, 0.922, 0.924]),
    ("Au", [1.000, 0.766, 0.336]),
    ("Cu", [0.955, 0.638, 0.538]),
    ("Cr", [0.549, 0.556, 0.554]),
    ("Ni_palik", [0.660, 0.609, 0.526]),
    ("Hg", [0.781, 0.779, 0.779]),
    ("W", [0.504, 0.498, 0.478]),
];

/// Fresnel reflectance at normal incidence between media of index `n1` and `n2`.
fn dielectric_f0(n1: f32, n2: f32) -> f32 {
    let r = (n1 - n2) / (n1 + n2);
    r * r
}

impl Loader<'_> {
    /// Maps a `<bsdf>` element (or a `<ref>` to one) onto a vlf material.
    pub(super) fn bsdf<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<BsdfInfo, MitsubaError> {
        if node.tag_name().name() == "ref" {
            let id = super::parse::required_attr(src, &self.params, node, "id")?;
            return self.bsdf_by_id(src, node, &id);
        }
        let props = Props::parse(src, &self.params, node)?;
        let ty = super::parse::required_attr(src, &self.params, node, "type")?;
        let place = src.place(node);
        let what = props.what.clone();
        let info = match ty.as_str() {
            "diffuse" => {
                let (kd, map) = self.reflectance_map(src, &props, "reflectance", 0.5)?;
                BsdfInfo {
                    material: Material::diffuse(kd),
                    two_sided: false,
                    maps: Maps { kd: map, ks: None },
                }
            }
            "conductor" | "roughconductor" => {
                let (spec, spec_map) =
                    self.reflectance_map(src, &props, "specular_reflectance", 1.0)?;
                let material = props.string(src, "material")?;
                let has_eta = props.get("eta").is_some() || props.get("k").is_some();
                let f0 = match (&material, has_eta) {
                    (Some((name, n)), true) if name != "none" => {
                        return Err(src.invalid(*n, "give either 'eta'/'k' or 'material', not both"))
                    }
                    (_, true) => {
                        let eta = self.color(src, &props, "eta", 0.0, Role::Unbounded)?;
                        let k = self.color(src, &props, "k", 1.0, Role::Unbounded)?;
                        let f0 = ((eta - 1.0) * (eta - 1.0) + k * k)
                            / ((eta + 1.0) * (eta + 1.0) + k * k);
                        if (f0 - Vec3::ONE).abs().max_element() > 1e-6 {
                            self.approximate(
                                &place,
                                &what,
                                "is a Fresnel conductor (eta, k), whose reflectance varies with angle",
                                &format!("a mirror of its normal-incidence reflectance {f0}"),
                            )?;
                        }
                        f0
                    }
                    (Some((name, n)), false) if name != "none" => {
                        let f0 = METALS
                            .iter()
                            .find(|(m, _)| m == name)
                            .map(|(_, c)| Vec3::from_array(*c))
                            .unwrap_or(Vec3::splat(0.9));
                        self.approximate(
                            &src.place(*n),
                            &what,
                            &format!(
                                "uses the measured metal '{name}' (vlf needs material=\"none\")"
                            ),
                            &format!("a mirror of reflectance {f0}"),
                        )?;
                        f0
                    }
                    _ => Vec3::ONE,
                };
                let glossiness = if ty == "roughconductor" {
                    self.alpha(src, &props, &place)?
                } else {
                    0.0
                };
                BsdfInfo {
                    material: Material {
                        ks: (spec * f0).min(Vec3::ONE),
                        glossiness,
                        ..Material::black()
                    },
                    two_sided: false,
                    maps: Maps {
                        kd: None,
                        ks: spec_map.map(|m| m.then(f0, Vec3::ZERO)),
                    },
                }
            }
            "blendbsdf" => {
                let w = self.scalar(src, &props, "weight", 0.5)?;
                if !(0.0..=1.0).contains(&w.0) {
                    return Err(src.invalid(
                        w.1.unwrap_or(node),
                        format!("blendbsdf weight {} is outside [0, 1]", w.0),
                    ));
                }
                let w = w.0;
                let inner = self.nested_bsdfs(src, &props)?;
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
                let glossiness =
                    if ka > 0.0 && kb > 0.0 && a.material.glossiness != b.material.glossiness {
                        let g =
                            (ka * a.material.glossiness + kb * b.material.glossiness) / (ka + kb);
                        self.approximate(
                            &place,
                            &what,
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
                    };
                if a.two_sided != b.two_sided {
                    self.approximate(
                        &place,
                        &what,
                        "blends a one-sided and a two-sided BSDF",
                        "a two-sided material",
                    )?;
                }
                let maps = Maps {
                    kd: self
                        .blend_maps(&place, &what, w, (&a, &b), |i| (i.maps.kd, i.material.kd))?,
                    ks: self
                        .blend_maps(&place, &what, w, (&a, &b), |i| (i.maps.ks, i.material.ks))?,
                };
                BsdfInfo {
                    material: Material {
                        kd: (1.0 - w) * a.material.kd + w * b.material.kd,
                        ks: (1.0 - w) * a.material.ks + w * b.material.ks,
                        glossiness,
                        emission: Vec3::ZERO,
                    },
                    two_sided: a.two_sided || b.two_sided,
                    maps,
                }
            }
            "twosided" => {
                let inner = self.nested_bsdfs(src, &props)?;
                match inner.as_slice() {
                    [one] => BsdfInfo {
                        two_sided: true,
                        ..*one
                    },
                    [front, back] => {
                        if front.material != back.material || front.maps != back.maps {
                            self.approximate(
                                &place,
                                &what,
                                "has different front and back BSDFs",
                                "the front BSDF on both sides",
                            )?;
                        }
                        BsdfInfo {
                            two_sided: true,
                            ..*front
                        }
                    }
                    _ => {
                        return Err(src.invalid(
                            node,
                            format!(
                                "twosided needs one or two nested BSDFs, found {}",
                                inner.len()
                            ),
                        ))
                    }
                }
            }
            "plastic" | "roughplastic" => {
                let ior =
                    self.ior(&props, "int_ior", 1.49) / self.ior(&props, "ext_ior", 1.000_277);
                let f0 = dielectric_f0(ior, 1.0);
                self.approximate(
                    &place,
                    &what,
                    "is a plastic (diffuse under a dielectric coating)",
                    &format!("diffuse (1 - {f0:.3}) * diffuse_reflectance plus a specular {f0:.3} * specular_reflectance"),
                )?;
                let (dr, dr_map) = self.reflectance_map(src, &props, "diffuse_reflectance", 0.5)?;
                let (sr, sr_map) =
                    self.reflectance_map(src, &props, "specular_reflectance", 1.0)?;
                let glossiness = if ty == "roughplastic" {
                    self.alpha(src, &props, &place)?
                } else {
                    0.0
                };
                props.ignore_all();
                BsdfInfo {
                    material: Material {
                        kd: dr * (1.0 - f0),
                        ks: sr * f0,
                        glossiness,
                        emission: Vec3::ZERO,
                    },
                    two_sided: false,
                    maps: Maps {
                        kd: dr_map.map(|m| m.then(Vec3::splat(1.0 - f0), Vec3::ZERO)),
                        ks: sr_map.map(|m| m.then(Vec3::splat(f0), Vec3::ZERO)),
                    },
                }
            }
            "dielectric" | "thindielectric" | "roughdielectric" => {
                let ior =
                    self.ior(&props, "int_ior", 1.5046) / self.ior(&props, "ext_ior", 1.000_277);
                let f0 = dielectric_f0(ior, 1.0);
                self.approximate(
                    &place,
                    &what,
                    "is transparent (vlf has no refraction)",
                    &format!("an opaque black mirror of reflectance {f0:.3}"),
                )?;
                let sr = self.reflectance(src, &props, "specular_reflectance", 1.0)?;
                let glossiness = if ty == "roughdielectric" {
                    self.alpha(src, &props, &place)?
                } else {
                    0.0
                };
                props.ignore_all();
                BsdfInfo {
                    material: Material {
                        ks: sr * f0,
                        glossiness,
                        ..Material::black()
                    },
                    two_sided: true,
                    maps: Maps::NONE,
                }
            }
            "principled" => {
                self.approximate(
                    &place,
                    &what,
                    "is a principled (Disney) BSDF",
                    "diffuse base_color * (1 - metallic) plus a specular lobe",
                )?;
                let base = self.reflectance(src, &props, "base_color", 0.5)?;
                let metallic = self.scalar(src, &props, "metallic", 0.0)?.0.clamp(0.0, 1.0);
                let specular = self.scalar(src, &props, "specular", 0.5)?.0.clamp(0.0, 1.0);
                let roughness = self
                    .scalar(src, &props, "roughness", 0.5)?
                    .0
                    .clamp(0.0, 1.0);
                props.ignore_all();
                let dielectric = 0.08 * specular;
                BsdfInfo {
                    material: Material {
                        kd: base * (1.0 - metallic) * (1.0 - dielectric),
                        ks: (base * metallic + Vec3::splat(dielectric * (1.0 - metallic)))
                            .min(Vec3::ONE),
                        glossiness: roughness * roughness,
                        emission: Vec3::ZERO,
                    },
                    two_sided: false,
                    maps: Maps::NONE,
                }
            }
            "mask" | "bumpmap" | "normalmap" => {
                self.approximate(
                    &place,
                    &what,
                    "masks or perturbs the surface (vlf has no opacity, bump or normal maps)",
                    "the nested BSDF alone",
                )?;
                props.ignore_all();
                let inner = self.nested_bsdfs(src, &props)?;
                match inner.first() {
                    Some(i) => *i,
                    None => return Err(src.invalid(node, format!("{what} needs a nested BSDF"))),
                }
            }
            "null" => {
                self.approximate(
                    &place,
                    &what,
                    "is invisible (vlf cannot pass rays through)",
                    "black",
                )?;
                BsdfInfo {
                    material: Material::black(),
                    two_sided: true,
                    maps: Maps::NONE,
                }
            }
            other => {
                self.approximate(
                    &place,
                    &what,
                    &format!("is a BSDF plugin '{other}' that vlf does not know"),
                    "diffuse reflectance 0.5",
                )?;
                props.ignore_all();
                BsdfInfo {
                    material: Material::default(),
                    two_sided: false,
                    maps: Maps::NONE,
                }
            }
        };
        for child in &props.children {
            let tag = child.tag_name().name();
            if tag != "bsdf" && tag != "ref" {
                return Err(src.invalid(*child, format!("<{tag}> is not allowed inside {what}")));
            }
        }
        self.warn_unused(src, &props);
        if let Some(id) = super::parse::attr(src, &self.params, node, "id")? {
            self.define(src, node, id, Named::Bsdf(info))?;
        }
        Ok(info)
    }

    /// The BSDF registered under `id`.
    pub(super) fn bsdf_by_id(
        &mut self,
        src: &Src,
        node: Node,
        id: &str,
    ) -> Result<BsdfInfo, MitsubaError> {
        match self.named.get(id) {
            Some(Named::Bsdf(info)) => Ok(*info),
            Some(other) => {
                Err(src.invalid(node, format!("'{id}' is a {}, not a BSDF", other.kind())))
            }
            None => Err(src.invalid(
                node,
                format!("no BSDF with id '{id}' is defined before this point"),
            )),
        }
    }

    /// The nested `<bsdf>`s and BSDF `<ref>`s of a wrapper, in order.
    fn nested_bsdfs<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
    ) -> Result<Vec<BsdfInfo>, MitsubaError> {
        let mut out = Vec::new();
        for child in props
            .children
            .iter()
            .filter(|c| matches!(c.tag_name().name(), "bsdf" | "ref"))
        {
            out.push(self.bsdf(src, *child)?);
        }
        for p in &props.props {
            if let Value::Ref(id) = &p.value {
                if matches!(self.named.get(id), Some(Named::Bsdf(_))) {
                    let _ = props.get(&p.name);
                    out.push(self.bsdf_by_id(src, p.node, id)?);
                }
            }
        }
        Ok(out)
    }

    /// Roughness from `alpha`, or `alpha_u`/`alpha_v` (averaged, with a warning, when they differ).
    fn alpha<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        place: &super::Place,
    ) -> Result<f32, MitsubaError> {
        props.ignore(&["distribution", "sample_visible"]);
        let (alpha, node) = if props.get("alpha_u").is_some() || props.get("alpha_v").is_some() {
            let (u, nu) = self.scalar(src, props, "alpha_u", 0.1)?;
            let (v, nv) = self.scalar(src, props, "alpha_v", 0.1)?;
            if u != v {
                self.warnings.push(format!(
                    "{place}: {}: anisotropic roughness alpha_u = {u}, alpha_v = {v} averaged to {}",
                    props.what,
                    0.5 * (u + v)
                ));
            }
            (0.5 * (u + v), nu.or(nv))
        } else {
            self.scalar(src, props, "alpha", 0.1)?
        };
        if !(0.0..=1.0).contains(&alpha) {
            return Err(MitsubaError::Invalid {
                place: node.map(|n| src.place(n)).unwrap_or_else(|| place.clone()),
                message: format!("roughness alpha {alpha} is outside [0, 1]"),
            });
        }
        Ok(alpha)
    }

    /// An index of refraction given as a number; named media fall back to `default`.
    fn ior(&self, props: &Props, name: &str, default: f32) -> f32 {
        match props.get(name).map(|p| &p.value) {
            Some(Value::Float(f)) if *f > 0.0 => *f,
            Some(Value::Integer(i)) if *i > 0 => *i as f32,
            _ => default,
        }
    }

    /// A reflectance-like colour: finite and in [0, 1] per channel.
    pub(super) fn reflectance<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        name: &str,
        default: f32,
    ) -> Result<Vec3, MitsubaError> {
        let c = self.color(src, props, name, default, Role::Reflectance)?;
        if c.max_element() > 1.0 {
            let node = props.get(name).map(|p| p.node).unwrap_or(props.node);
            return Err(src.invalid(
                node,
                format!(
                    "'{name}' of {} is {c}; a reflectance must lie in [0, 1]",
                    props.what
                ),
            ));
        }
        Ok(c)
    }

    /// A non-negative colour parameter: rgb, float, spectrum (turned into
    /// sRGB for its `role` as Mitsuba's RGB variants do), the spectrum
    /// plugins; textures only when approximating.
    pub(super) fn color<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        name: &str,
        default: f32,
        role: Role,
    ) -> Result<Vec3, MitsubaError> {
        let Some(p) = props.get(name) else {
            return Ok(Vec3::splat(default));
        };
        let place = src.place(p.node);
        let c = match &p.value {
            Value::Color(c) => *c,
            Value::Float(f) => Vec3::splat(*f),
            Value::Integer(i) => Vec3::splat(*i as f32),
            Value::Spectrum(spectrum) => {
                let spectrum = spectrum.clone();
                self.spectrum_rgb(
                    &place,
                    &format!("<spectrum name=\"{name}\">"),
                    &spectrum,
                    role,
                )
            }
            Value::Texture(node) if is_spectrum_plugin(src, &self.params, *node)? => {
                match self.spectrum_plugin(src, *node)? {
                    SpectrumPlugin::Rgb(c) => c,
                    SpectrumPlugin::Spectrum(spectrum) => {
                        let ty = node.attribute("type").unwrap_or("?");
                        let what =
                            format!("<{} type=\"{ty}\" name=\"{name}\">", node.tag_name().name());
                        self.spectrum_rgb(&place, &what, &spectrum, role)
                    }
                }
            }
            Value::Texture(node) => {
                let (mean, how) = if self.options.approximate {
                    self.texture_mean(src, *node)?
                } else {
                    (Vec3::splat(0.5), "its mean value".to_string())
                };
                let ty = node.attribute("type").unwrap_or("?");
                self.approximate(
                    &place,
                    &format!("<{} type=\"{ty}\" name=\"{name}\">", node.tag_name().name()),
                    "is a texture (vlf materials are uniform)",
                    &format!("{how} {mean}"),
                )?;
                mean
            }
            Value::Ref(id) => match self.named.get(id) {
                Some(Named::Spectrum(plugin)) => match plugin.clone() {
                    SpectrumPlugin::Rgb(c) => c,
                    SpectrumPlugin::Spectrum(spectrum) => self.spectrum_rgb(
                        &place,
                        &format!("<ref name=\"{name}\" id=\"{id}\">"),
                        &spectrum,
                        role,
                    ),
                },
                Some(Named::Texture(found)) => {
                    let (mean, how) = (found.mean, found.how.clone());
                    self.approximate(
                        &place,
                        &format!("<ref name=\"{name}\" id=\"{id}\">"),
                        "refers to a texture where vlf reads one colour",
                        &format!("{how} {mean}"),
                    )?;
                    mean
                }
                Some(other) => {
                    return Err(src.invalid(
                        p.node,
                        format!("'{id}' is a {}, not a texture", other.kind()),
                    ))
                }
                None => {
                    return Err(src.invalid(
                        p.node,
                        format!("no texture with id '{id}' is defined before this point"),
                    ))
                }
            },
            other => {
                return Err(src.invalid(
                    p.node,
                    format!(
                        "'{name}' of {} must be a colour, not a {:?}",
                        props.what, other
                    ),
                ))
            }
        };
        if !c.is_finite() || c.min_element() < 0.0 {
            return Err(src.invalid(
                p.node,
                format!(
                    "'{name}' of {} is {c}; it must be finite and >= 0",
                    props.what
                ),
            ));
        }
        Ok(c)
    }

    /// A scalar parameter (float; rgb or texture reduced to its mean when approximating).
    pub(super) fn scalar<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        name: &str,
        default: f32,
    ) -> Result<(f32, Option<Node<'a, 'i>>), MitsubaError> {
        let Some(p) = props.get(name) else {
            return Ok((default, None));
        };
        match &p.value {
            Value::Float(f) => Ok((*f, Some(p.node))),
            Value::Integer(i) => Ok((*i as f32, Some(p.node))),
            Value::Color(c) if c.x == c.y && c.y == c.z => Ok((c.x, Some(p.node))),
            Value::Spectrum(Spectrum::Uniform(v)) => Ok((*v as f32, Some(p.node))),
            _ => {
                let c = self.color(src, props, name, default, Role::Reflectance)?;
                let m = (c.x + c.y + c.z) / 3.0;
                if c.x != c.y || c.y != c.z {
                    self.approximate(
                        &src.place(p.node),
                        &format!("'{name}' of {}", props.what),
                        "is a colour where vlf needs one number",
                        &format!("its mean {m}"),
                    )?;
                }
                Ok((m, Some(p.node)))
            }
        }
    }

    /// The sRGB of `spectrum` in `role`; a colour out of gamut is clamped
    /// with a warning, as Mitsuba clamps it.
    fn spectrum_rgb(&mut self, place: &Place, what: &str, spectrum: &Spectrum, role: Role) -> Vec3 {
        let c = spectrum.to_srgb(role);
        if let Some(raw) = c.clamped_from {
            self.warnings.push(format!(
                "{place}: {what} is outside the sRGB gamut ({raw}); clamped to {} \
                 as Mitsuba clamps it",
                c.rgb
            ));
        }
        c.rgb
    }

    /// Reads a spectrum plugin element (`<spectrum type=...>`, or a
    /// `<texture>` of a spectrum plugin type): `uniform`, `rawconstant`,
    /// `srgb`, `d65` (RGB in Mitsuba's RGB variants), `regular`, `irregular`, `blackbody`
    /// (spectra, turned into sRGB by the parameter's role).
    pub(super) fn spectrum_plugin<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<SpectrumPlugin, MitsubaError> {
        let ty = super::parse::required_attr(src, &self.params, node, "type")?;
        let props = Props::parse(src, &self.params, node)?;
        let what = props.what.clone();
        let number =
            |props: &Props<'a, 'i>, key: &str, default: Option<f64>| -> Result<f64, MitsubaError> {
                match props.float(src, key)? {
                    Some((v, _)) => Ok(v as f64),
                    None => default
                        .ok_or_else(|| src.invalid(node, format!("{what} needs a float '{key}'"))),
                }
            };
        let text = |props: &Props<'a, 'i>, key: &str| -> Result<String, MitsubaError> {
            props
                .string(src, key)?
                .map(|(s, _)| s)
                .ok_or_else(|| src.invalid(node, format!("{what} needs a string '{key}'")))
        };
        let bad = |m: String| src.invalid(node, format!("{what} {m}"));
        let range = |props: &Props<'a, 'i>| -> Result<(f64, f64), MitsubaError> {
            Ok((
                number(props, "wavelength_min", Some(360.0))?,
                number(props, "wavelength_max", Some(830.0))?,
            ))
        };
        let out = match ty.as_str() {
            "uniform" => {
                let v = number(&props, "value", None)?;
                props.ignore(&["wavelength_min", "wavelength_max"]);
                SpectrumPlugin::Rgb(Vec3::splat(v as f32))
            }
            "rawconstant" => {
                let v = match props.get("value").map(|p| &p.value) {
                    Some(Value::Point(c)) | Some(Value::Color(c)) => *c,
                    _ => Vec3::splat(number(&props, "value", None)? as f32),
                };
                SpectrumPlugin::Rgb(v)
            }
            "srgb" => {
                if props.get("color").is_none() {
                    return Err(bad("needs a 'color'".into()));
                }
                let c = self.color(src, &props, "color", 0.0, Role::Unbounded)?;
                let unbounded = props.boolean(src, "unbounded", false)?;
                if !unbounded && c.max_element() > 1.0 {
                    return Err(bad(format!(
                        "color {c} must lie in [0, 1] (or set 'unbounded')"
                    )));
                }
                SpectrumPlugin::Rgb(c)
            }
            "d65" => {
                let scale = number(&props, "scale", Some(1.0))? as f32;
                if props.get("color").is_some() {
                    SpectrumPlugin::Rgb(
                        self.color(src, &props, "color", 0.0, Role::Unbounded)? * scale,
                    )
                } else {
                    SpectrumPlugin::Rgb(Vec3::splat(scale))
                }
            }
            "regular" => {
                // Unlike a black body's, Mitsuba's regular spectrum has no default range.
                let min = number(&props, "wavelength_min", None)?;
                let max = number(&props, "wavelength_max", None)?;
                let values = text(&props, "values")?;
                SpectrumPlugin::Spectrum(Spectrum::regular(&values, min, max).map_err(bad)?)
            }
            "irregular" => {
                let wavelengths = text(&props, "wavelengths")?;
                let values = text(&props, "values")?;
                SpectrumPlugin::Spectrum(Spectrum::irregular(&wavelengths, &values).map_err(bad)?)
            }
            "blackbody" => {
                let temperature = number(&props, "temperature", None)?;
                let (min, max) = range(&props)?;
                SpectrumPlugin::Spectrum(Spectrum::blackbody(temperature, min, max).map_err(bad)?)
            }
            other => {
                return Err(bad(format!(
                    "is an unknown spectrum plugin '{other}' (Mitsuba has uniform, \
                     rawconstant, srgb, d65, regular, irregular, blackbody)"
                )))
            }
        };
        if let Some(child) = props.children.first() {
            return Err(src.invalid(
                *child,
                format!("<{}> is not allowed inside {what}", child.tag_name().name()),
            ));
        }
        self.warn_unused(src, &props);
        Ok(out)
    }
}

/// What a spectrum plugin stands for in Mitsuba's RGB variants.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum SpectrumPlugin {
    /// An RGB value whatever the parameter (`uniform`, `srgb`, `d65`).
    Rgb(Vec3),
    /// A spectrum, turned into sRGB by the parameter's role.
    Spectrum(Spectrum),
}

/// The spectrum plugins, whose values vlf reads exactly.
pub(super) const SPECTRUM_PLUGINS: [&str; 6] = [
    "uniform",
    "srgb",
    "d65",
    "regular",
    "irregular",
    "blackbody",
];

/// Whether `node` (a `<spectrum type=...>` or a `<texture>`) is a spectrum plugin.
pub(super) fn is_spectrum_plugin(
    src: &Src,
    params: &Params,
    node: Node,
) -> Result<bool, MitsubaError> {
    if node.tag_name().name() == "spectrum" {
        return Ok(true);
    }
    let ty = super::parse::attr(src, params, node, "type")?.unwrap_or_default();
    Ok(SPECTRUM_PLUGINS.contains(&ty.as_str()))
}
