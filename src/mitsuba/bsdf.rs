//! Mitsuba BSDFs, textures and colour parameters mapped onto the vlf
//! [`Material`]; see the table in the parent module's documentation and,
//! with each mapping's error against Mitsuba 3, in docs/scenes.md.
//!
//! Only materials: geometry and sensors are handled in the parent module.
//! This module dispatches a `<bsdf>` by plugin and reads its parameters;
//! [`plugins`] holds one mapping per plugin.

use super::parse::{Params, Props, Src, Value};
use super::spectrum::{Role, Spectrum};
use super::texture::Maps;
use super::{Loader, MitsubaError, Named, Place};
use crate::scene::Material;
use glam::Vec3;
use roxmltree::Node;

mod plugins;

/// A mapped BSDF: the vlf material (no emission yet) and whether it is two-sided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BsdfInfo {
    pub material: Material,
    pub two_sided: bool,
    /// The channels that read a texture (their means are in `material`).
    pub maps: Maps,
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
        let rough = ty.starts_with("rough");
        let info = match ty.as_str() {
            "diffuse" => self.diffuse_bsdf(src, &props)?,
            "conductor" | "roughconductor" => self.conductor_bsdf(src, &props, rough, &place)?,
            "plastic" | "roughplastic" => self.plastic_bsdf(src, &props, rough, &place)?,
            "blendbsdf" => self.blend_bsdf(src, node, &props, &place)?,
            "twosided" => self.twosided_bsdf(src, node, &props, &place)?,
            "mask" => self.mask_bsdf(src, node, &props, &place)?,
            "principled" => self.principled_bsdf(src, &props, &place)?,
            "dielectric" | "thindielectric" | "roughdielectric" => {
                self.dielectric_bsdf(src, &props, &ty, &place)?
            }
            "bumpmap" | "normalmap" => {
                self.approximate(
                    &place,
                    &what,
                    "perturbs the surface (vlf has no bump or normal maps)",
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

    /// An index of refraction: a number > 0 or one of Mitsuba's named media.
    fn ior<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        name: &str,
        default: f32,
    ) -> Result<f32, MitsubaError> {
        let Some(p) = props.get(name) else {
            return Ok(default);
        };
        let v = match &p.value {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f32,
            Value::Str(s) => match plugins::named_ior(s) {
                Some(v) => v,
                None => {
                    return Err(src.invalid(
                        p.node,
                        format!("'{name}' of {}: unknown medium '{s}'", props.what),
                    ))
                }
            },
            other => {
                return Err(src.invalid(
                    p.node,
                    format!(
                        "'{name}' of {} must be a number or a medium's name, not a {other:?}",
                        props.what
                    ),
                ))
            }
        };
        if !v.is_finite() || v <= 0.0 {
            return Err(src.invalid(
                p.node,
                format!(
                    "'{name}' of {} is {v}; an index of refraction must be > 0",
                    props.what
                ),
            ));
        }
        Ok(v)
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
                let plugin = self.spectrum_plugin(src, *node)?;
                let ty = node.attribute("type").unwrap_or("?");
                let what = format!("<{} type=\"{ty}\" name=\"{name}\">", node.tag_name().name());
                self.plugin_rgb(&place, &what, plugin, role)
            }
            Value::Texture(node) => self.texture_color(src, &place, *node, name)?,
            Value::Ref(id) => self.ref_color(src, p.node, &place, name, id, role)?,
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

    /// The colour of a spectrum plugin: its RGB, or its spectrum's sRGB in `role`.
    fn plugin_rgb(
        &mut self,
        place: &Place,
        what: &str,
        plugin: SpectrumPlugin,
        role: Role,
    ) -> Vec3 {
        match plugin {
            SpectrumPlugin::Rgb(c) => c,
            SpectrumPlugin::Spectrum(spectrum) => self.spectrum_rgb(place, what, &spectrum, role),
        }
    }

    /// A texture where a colour is read: refused, or its mean when approximating.
    fn texture_color<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        place: &Place,
        node: Node<'a, 'i>,
        name: &str,
    ) -> Result<Vec3, MitsubaError> {
        let (mean, how) = if self.options.approximate {
            self.texture_mean(src, node)?
        } else {
            (Vec3::splat(0.5), "its mean value".to_string())
        };
        let ty = node.attribute("type").unwrap_or("?");
        self.approximate(
            place,
            &format!("<{} type=\"{ty}\" name=\"{name}\">", node.tag_name().name()),
            "is a texture (vlf materials are uniform)",
            &format!("{how} {mean}"),
        )?;
        Ok(mean)
    }

    /// The colour of `<ref name=... id=...>`: a spectrum plugin's, or a texture's mean when approximating.
    fn ref_color(
        &mut self,
        src: &Src,
        node: Node,
        place: &Place,
        name: &str,
        id: &str,
        role: Role,
    ) -> Result<Vec3, MitsubaError> {
        let what = format!("<ref name=\"{name}\" id=\"{id}\">");
        match self.named.get(id) {
            Some(Named::Spectrum(plugin)) => {
                let plugin = plugin.clone();
                Ok(self.plugin_rgb(place, &what, plugin, role))
            }
            Some(Named::Texture(found)) => {
                let (mean, how) = (found.mean, found.how.clone());
                self.approximate(
                    place,
                    &what,
                    "refers to a texture where vlf reads one colour",
                    &format!("{how} {mean}"),
                )?;
                Ok(mean)
            }
            Some(other) => {
                Err(src.invalid(node, format!("'{id}' is a {}, not a texture", other.kind())))
            }
            None => Err(src.invalid(
                node,
                format!("no texture with id '{id}' is defined before this point"),
            )),
        }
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
        let r = PluginReader {
            src,
            node,
            props: &props,
            what: &what,
        };
        let out = match ty.as_str() {
            "uniform" => {
                let v = r.number("value", None)?;
                props.ignore(&["wavelength_min", "wavelength_max"]);
                SpectrumPlugin::Rgb(Vec3::splat(v as f32))
            }
            "rawconstant" => {
                let v = match props.get("value").map(|p| &p.value) {
                    Some(Value::Point(c)) | Some(Value::Color(c)) => *c,
                    _ => Vec3::splat(r.number("value", None)? as f32),
                };
                SpectrumPlugin::Rgb(v)
            }
            "srgb" => self.srgb_plugin(&r)?,
            "d65" => self.d65_plugin(&r)?,
            "regular" => {
                // Unlike a black body's, Mitsuba's regular spectrum has no default range.
                let min = r.number("wavelength_min", None)?;
                let max = r.number("wavelength_max", None)?;
                let values = r.text("values")?;
                SpectrumPlugin::Spectrum(
                    Spectrum::regular(&values, min, max).map_err(|m| r.bad(m))?,
                )
            }
            "irregular" => {
                let wavelengths = r.text("wavelengths")?;
                let values = r.text("values")?;
                SpectrumPlugin::Spectrum(
                    Spectrum::irregular(&wavelengths, &values).map_err(|m| r.bad(m))?,
                )
            }
            "blackbody" => {
                let temperature = r.number("temperature", None)?;
                let min = r.number("wavelength_min", Some(360.0))?;
                let max = r.number("wavelength_max", Some(830.0))?;
                SpectrumPlugin::Spectrum(
                    Spectrum::blackbody(temperature, min, max).map_err(|m| r.bad(m))?,
                )
            }
            other => {
                return Err(r.bad(format!(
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

    /// An `srgb` spectrum plugin: its `color`, in [0, 1] unless `unbounded`.
    fn srgb_plugin(&mut self, r: &PluginReader) -> Result<SpectrumPlugin, MitsubaError> {
        if r.props.get("color").is_none() {
            return Err(r.bad("needs a 'color'".into()));
        }
        let c = self.color(r.src, r.props, "color", 0.0, Role::Unbounded)?;
        let unbounded = r.props.boolean(r.src, "unbounded", false)?;
        if !unbounded && c.max_element() > 1.0 {
            return Err(r.bad(format!("color {c} must lie in [0, 1] (or set 'unbounded')")));
        }
        Ok(SpectrumPlugin::Rgb(c))
    }

    /// A `d65` spectrum plugin: its `color` (white without one) times `scale`.
    fn d65_plugin(&mut self, r: &PluginReader) -> Result<SpectrumPlugin, MitsubaError> {
        let scale = r.number("scale", Some(1.0))? as f32;
        Ok(if r.props.get("color").is_some() {
            SpectrumPlugin::Rgb(self.color(r.src, r.props, "color", 0.0, Role::Unbounded)? * scale)
        } else {
            SpectrumPlugin::Rgb(Vec3::splat(scale))
        })
    }
}

/// Reads the properties of one spectrum plugin element, with messages naming it.
struct PluginReader<'s, 'a, 'i> {
    src: &'s Src<'a, 'i>,
    node: Node<'a, 'i>,
    props: &'s Props<'a, 'i>,
    /// The element, for messages.
    what: &'s str,
}

impl PluginReader<'_, '_, '_> {
    /// The float `key`, else `default`; an error when neither is there.
    fn number(&self, key: &str, default: Option<f64>) -> Result<f64, MitsubaError> {
        match self.props.float(self.src, key)? {
            Some((v, _)) => Ok(v as f64),
            None => default.ok_or_else(|| {
                self.src
                    .invalid(self.node, format!("{} needs a float '{key}'", self.what))
            }),
        }
    }

    /// The string `key`; an error when it is not there.
    fn text(&self, key: &str) -> Result<String, MitsubaError> {
        self.props
            .string(self.src, key)?
            .map(|(s, _)| s)
            .ok_or_else(|| {
                self.src
                    .invalid(self.node, format!("{} needs a string '{key}'", self.what))
            })
    }

    /// An error at the element: `what` followed by `m`.
    fn bad(&self, m: String) -> MitsubaError {
        self.src.invalid(self.node, format!("{} {m}", self.what))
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
