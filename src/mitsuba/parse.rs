//! XML plumbing for the Mitsuba loader: places, `$name` substitution, typed
//! property elements (`float`, `rgb`, `point`, `transform`, ...) and transforms.
//!
//! Knows nothing of shapes, BSDFs or sensors; those live in the parent module.

use super::spectrum::Spectrum;
use super::{MitsubaError, Place};
use glam::{Mat3, Mat4, Vec3};
use roxmltree::{Document, Node};
use std::cell::{Cell, RefCell};
use std::collections::{HashMap, HashSet};
use std::path::Path;

/// One parsed XML source (the top file or an included one).
pub(super) struct Src<'a, 'i> {
    pub doc: &'a Document<'i>,
    pub file: &'a str,
    pub dir: &'a Path,
    /// Scene format major version (Mitsuba 0.x files use camelCase names).
    pub legacy: bool,
}

impl<'a, 'i> Src<'a, 'i> {
    /// The file, line and column where `node` starts.
    pub fn place(&self, node: Node) -> Place {
        let pos = self.doc.text_pos_at(node.range().start);
        Place {
            file: self.file.to_string(),
            line: pos.row,
            column: pos.col,
        }
    }

    /// An `Invalid` error at `node`.
    pub fn invalid(&self, node: Node, message: impl Into<String>) -> MitsubaError {
        MitsubaError::Invalid {
            place: self.place(node),
            message: message.into(),
        }
    }
}

/// The longest value `$name` substitution may make (64 KiB).
pub(super) const MAX_SUBSTITUTED: usize = 1 << 16;

/// `$name` parameters: set from the command line (`-D name=value`, which
/// win) and by `<default>` elements.
pub(super) struct Params {
    /// Each parameter's value.
    pub values: HashMap<String, String>,
    /// The names a substitution has used so far.
    used: RefCell<HashSet<String>>,
}

impl Params {
    /// Parameters with the given values, none used yet.
    pub fn new(values: HashMap<String, String>) -> Self {
        Params {
            values,
            used: RefCell::new(HashSet::new()),
        }
    }

    /// Whether a `$name` has been substituted.
    pub fn was_used(&self, name: &str) -> bool {
        self.used.borrow().contains(name)
    }

    /// Marks every parameter that `text` mentions as `$name` as used, as
    /// Mitsuba substitutes every attribute of a file, including those of
    /// elements vlf does not read (a `<sampler>`'s sample count).
    pub fn mark_mentions(&self, text: &str) {
        let mut rest = text;
        while let Some(i) = rest.find('$') {
            let after = &rest[i + 1..];
            let len = after
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(after.len());
            let name = &after[..len];
            if self.values.contains_key(name) && !self.was_used(name) {
                self.used.borrow_mut().insert(name.to_string());
            }
            rest = &after[len..];
        }
    }

    /// Replaces every `$name` in `text` by its value; an unknown name is an
    /// error, and so is a result longer than [`MAX_SUBSTITUTED`] bytes (and
    /// than `text`): defaults built from defaults double at each step.
    pub fn substitute(&self, text: &str) -> Result<String, String> {
        if !text.contains('$') {
            return Ok(text.to_string());
        }
        let cap = text.len().max(MAX_SUBSTITUTED);
        let mut out = String::with_capacity(text.len());
        let mut rest = text;
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let after = &rest[i + 1..];
            let len = after
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(after.len());
            if len == 0 {
                out.push('$');
                rest = after;
                continue;
            }
            let name = &after[..len];
            let Some(v) = self.values.get(name) else {
                return Err(format!(
                    "parameter '${name}' is not defined (add <default name=\"{name}\" value=\"...\"/> or give -D {name}=...)"
                ));
            };
            if out.len() + v.len() > cap {
                return Err(format!(
                    "substituting '${name}' makes the value longer than {cap} bytes"
                ));
            }
            out.push_str(v);
            if !self.was_used(name) {
                self.used.borrow_mut().insert(name.to_string());
            }
            rest = &after[len..];
        }
        out.push_str(rest);
        Ok(out)
    }
}

/// Reads attribute `name` of `node` with `$name` substitution.
pub(super) fn attr(
    src: &Src,
    params: &Params,
    node: Node,
    name: &str,
) -> Result<Option<String>, MitsubaError> {
    match node.attribute(name) {
        None => Ok(None),
        Some(raw) => params.substitute(raw).map(Some).map_err(|m| {
            src.invalid(
                node,
                format!("<{}> attribute '{name}': {m}", node.tag_name().name()),
            )
        }),
    }
}

/// Like [`attr`] but the attribute must be present.
pub(super) fn required_attr(
    src: &Src,
    params: &Params,
    node: Node,
    name: &str,
) -> Result<String, MitsubaError> {
    attr(src, params, node, name)?.ok_or_else(|| {
        src.invalid(
            node,
            format!("<{}> needs a '{name}' attribute", node.tag_name().name()),
        )
    })
}

/// Splits a list of numbers separated by commas and/or whitespace.
pub(super) fn numbers(text: &str) -> Option<Vec<f32>> {
    text.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<f32>().ok())
        .collect()
}

/// Converts a Mitsuba 0.x camelCase property name to Mitsuba 3's snake_case.
pub(super) fn snake_case(name: &str) -> String {
    let mut out = String::with_capacity(name.len() + 4);
    for c in name.chars() {
        if c.is_ascii_uppercase() {
            out.push('_');
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// A 4x4 transform plus, if it contains a `lookat`, the distance to its target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Xform {
    pub matrix: Mat4,
    pub lookat_distance: Option<f32>,
}

impl Default for Xform {
    fn default() -> Self {
        Xform {
            matrix: Mat4::IDENTITY,
            lookat_distance: None,
        }
    }
}

impl Xform {
    /// The linear 3x3 part.
    pub fn linear(&self) -> Mat3 {
        Mat3::from_mat4(self.matrix)
    }

    /// Whether the bottom row is `0 0 0 1` (no projection).
    pub fn is_affine(&self) -> bool {
        let r = self.matrix.row(3);
        r.x.abs() < 1e-6 && r.y.abs() < 1e-6 && r.z.abs() < 1e-6 && (r.w - 1.0).abs() < 1e-6
    }

    /// Transforms a point.
    pub fn point(&self, p: Vec3) -> Vec3 {
        self.matrix.transform_point3(p)
    }

    /// Transforms a normal (inverse transpose), not normalised.
    pub fn normal_matrix(&self) -> Mat3 {
        self.linear().inverse().transpose()
    }
}

/// Parses a `<transform>` element: each child left-multiplies the matrix so far.
pub(super) fn transform(src: &Src, params: &Params, node: Node) -> Result<Xform, MitsubaError> {
    let mut x = Xform::default();
    for child in node.children().filter(|n| n.is_element()) {
        let tag = child.tag_name().name();
        let step = TransformStep {
            src,
            params,
            node: child,
            tag,
        };
        let step = match tag {
            "translate" => step.translate()?,
            "scale" => step.scale()?,
            "rotate" => step.rotate()?,
            "matrix" => step.matrix()?,
            "lookat" => {
                let (m, distance) = step.lookat()?;
                x.lookat_distance = Some(distance);
                m
            }
            other => {
                return Err(src.invalid(
                    child,
                    format!("unknown transform element <{other}> (expected translate, rotate, scale, matrix or lookat)"),
                ))
            }
        };
        if !step.is_finite() {
            return Err(src.invalid(child, format!("<{tag}> is not finite")));
        }
        x.matrix = step * x.matrix;
    }
    Ok(x)
}

/// One child of a `<transform>` (`<translate>`, `<rotate>`, ...) and what reads its attributes.
struct TransformStep<'s, 'a, 'i> {
    src: &'s Src<'a, 'i>,
    params: &'s Params,
    node: Node<'a, 'i>,
    tag: &'s str,
}

impl TransformStep<'_, '_, '_> {
    /// The number in attribute `name`, or `default` when it is absent.
    fn num(&self, name: &str, default: f32) -> Result<f32, MitsubaError> {
        let tag = self.tag;
        match attr(self.src, self.params, self.node, name)? {
            None => Ok(default),
            Some(s) => s.trim().parse::<f32>().map_err(|_| {
                self.src.invalid(
                    self.node,
                    format!("<{tag}> attribute '{name}' = '{s}' is not a number"),
                )
            }),
        }
    }

    /// The three numbers in attribute `name`, if it is given.
    fn triple(&self, name: &str) -> Result<Option<Vec3>, MitsubaError> {
        let tag = self.tag;
        match attr(self.src, self.params, self.node, name)? {
            None => Ok(None),
            Some(s) => match numbers(&s).as_deref() {
                Some([a, b, c]) => Ok(Some(Vec3::new(*a, *b, *c))),
                _ => Err(self.src.invalid(
                    self.node,
                    format!("<{tag}> attribute '{name}' = '{s}' must be three numbers"),
                )),
            },
        }
    }

    /// The vector of attributes `x`, `y`, `z`, each `default` when absent.
    fn xyz(&self, default: f32) -> Result<Vec3, MitsubaError> {
        Ok(Vec3::new(
            self.num("x", default)?,
            self.num("y", default)?,
            self.num("z", default)?,
        ))
    }

    /// `<translate value="..."/>` or `x`, `y`, `z`.
    fn translate(&self) -> Result<Mat4, MitsubaError> {
        let v = match self.triple("value")? {
            Some(v) => v,
            None => self.xyz(0.0)?,
        };
        Ok(Mat4::from_translation(v))
    }

    /// `<scale value="..."/>` (one or three numbers) or `x`, `y`, `z`; finite and non-zero.
    fn scale(&self) -> Result<Mat4, MitsubaError> {
        let (src, child) = (self.src, self.node);
        let v = match attr(src, self.params, child, "value")? {
            Some(s) => match numbers(&s).as_deref() {
                Some([a]) => Vec3::splat(*a),
                Some([a, b, c]) => Vec3::new(*a, *b, *c),
                _ => {
                    return Err(src.invalid(
                        child,
                        format!("<scale> value '{s}' must be one or three numbers"),
                    ))
                }
            },
            None => self.xyz(1.0)?,
        };
        if !v.is_finite() || v.x * v.y * v.z == 0.0 {
            return Err(src.invalid(child, format!("<scale> {v} must be finite and non-zero")));
        }
        Ok(Mat4::from_scale(v))
    }

    /// `<rotate angle="..."/>` in degrees about `axis` (or `value`, or `x`, `y`, `z`).
    fn rotate(&self) -> Result<Mat4, MitsubaError> {
        let axis = match self.triple("axis")? {
            Some(a) => a,
            None => match self.triple("value")? {
                Some(a) => a,
                None => self.xyz(0.0)?,
            },
        };
        let angle = self.num("angle", 0.0)?;
        if !(axis.is_finite() && axis.length() > 0.0 && angle.is_finite()) {
            return Err(self.src.invalid(
                self.node,
                format!("<rotate> needs a non-zero finite axis and angle (got axis {axis}, angle {angle})"),
            ));
        }
        Ok(Mat4::from_axis_angle(axis.normalize(), angle.to_radians()))
    }

    /// `<matrix value="..."/>`: 16 (or 9) numbers, row by row.
    fn matrix(&self) -> Result<Mat4, MitsubaError> {
        let s = required_attr(self.src, self.params, self.node, "value")?;
        match numbers(&s) {
            Some(v) if v.len() == 16 => Ok(Mat4::from_cols_slice(&v).transpose()),
            Some(v) if v.len() == 9 => Ok(Mat4::from_mat3(Mat3::from_cols_slice(&v).transpose())),
            _ => Err(self.src.invalid(
                self.node,
                format!("<matrix> value must be 16 (or 9) numbers, row by row; got '{s}'"),
            )),
        }
    }

    /// `<lookat origin=... target=... up=.../>`: the camera frame, and the distance to the target.
    fn lookat(&self) -> Result<(Mat4, f32), MitsubaError> {
        let need = |name: &str| -> Result<Vec3, MitsubaError> {
            self.triple(name)?.ok_or_else(|| {
                self.src
                    .invalid(self.node, format!("<lookat> needs '{name}'"))
            })
        };
        let origin = need("origin")?;
        let target = need("target")?;
        let up = self.triple("up")?.unwrap_or(Vec3::Y);
        let dir = (target - origin).normalize_or_zero();
        let left = up.cross(dir).normalize_or_zero();
        if dir == Vec3::ZERO || left == Vec3::ZERO {
            return Err(self.src.invalid(
                self.node,
                "<lookat> origin equals target, or up is parallel to the viewing direction",
            ));
        }
        let new_up = dir.cross(left);
        let m = Mat4::from_cols(
            left.extend(0.0),
            new_up.extend(0.0),
            dir.extend(0.0),
            origin.extend(1.0),
        );
        Ok((m, (target - origin).length()))
    }
}

/// `v` as a finite number; `bad(v, want)` says what it is not.
fn finite_float(v: &str, bad: &dyn Fn(&str, &str) -> MitsubaError) -> Result<f32, MitsubaError> {
    let f = v.trim().parse::<f32>().map_err(|_| bad(v, "a number"))?;
    if !f.is_finite() {
        return Err(bad(v, "finite"));
    }
    Ok(f)
}

/// A typed property value.
#[derive(Debug, Clone)]
pub(super) enum Value<'a, 'i> {
    Float(f32),
    Integer(i64),
    Bool(bool),
    Str(String),
    /// An RGB triple from `rgb`.
    Color(Vec3),
    /// A `<spectrum>` given by `value` (uniform or wavelength:value pairs) or `filename`.
    Spectrum(Spectrum),
    Point(Vec3),
    Transform(Xform),
    /// A nested `<texture name=...>` element, or a `<spectrum type=...>` plugin.
    Texture(Node<'a, 'i>),
    /// `<ref name=... id=.../>`.
    Ref(String),
}

impl Value<'_, '_> {
    fn kind(&self) -> &'static str {
        match self {
            Value::Float(_) => "float",
            Value::Integer(_) => "integer",
            Value::Bool(_) => "boolean",
            Value::Str(_) => "string",
            Value::Color(_) | Value::Spectrum(_) => "rgb/spectrum",
            Value::Point(_) => "point/vector",
            Value::Transform(_) => "transform",
            Value::Texture(_) => "texture",
            Value::Ref(_) => "ref",
        }
    }
}

/// One named property of an object element.
pub(super) struct Prop<'a, 'i> {
    pub name: String,
    pub node: Node<'a, 'i>,
    pub value: Value<'a, 'i>,
    used: Cell<bool>,
}

/// The properties and nested objects of one object element (`shape`, `bsdf`, ...).
pub(super) struct Props<'a, 'i> {
    /// The element itself.
    pub node: Node<'a, 'i>,
    /// `<tag type="...">` for messages.
    pub what: String,
    pub props: Vec<Prop<'a, 'i>>,
    /// Nested object elements and unnamed `ref`s, in order.
    pub children: Vec<Node<'a, 'i>>,
}

const PROPERTY_TAGS: [&str; 10] = [
    "float",
    "integer",
    "boolean",
    "string",
    "rgb",
    "spectrum",
    "point",
    "vector",
    "transform",
    "texture",
];

/// Elements that are objects (plugins) rather than properties.
pub(super) const OBJECT_TAGS: [&str; 12] = [
    "shape",
    "bsdf",
    "emitter",
    "sensor",
    "film",
    "sampler",
    "rfilter",
    "integrator",
    "medium",
    "phase",
    "volume",
    "ref",
];

impl<'a, 'i> Props<'a, 'i> {
    /// Parses every child of `node`.
    pub fn parse(
        src: &Src<'a, 'i>,
        params: &Params,
        node: Node<'a, 'i>,
    ) -> Result<Self, MitsubaError> {
        let ty = attr(src, params, node, "type")?.unwrap_or_default();
        let what = format!("<{} type=\"{ty}\">", node.tag_name().name());
        let mut out = Props {
            node,
            what,
            props: Vec::new(),
            children: Vec::new(),
        };
        for child in node.children().filter(|n| n.is_element()) {
            let tag = child.tag_name().name();
            let named = attr(src, params, child, "name")?;
            if tag == "ref" && named.is_none() {
                out.children.push(child);
                continue;
            }
            if !PROPERTY_TAGS.contains(&tag) && tag != "ref" {
                if OBJECT_TAGS.contains(&tag) {
                    out.children.push(child);
                    continue;
                }
                return Err(src.invalid(
                    child,
                    format!("unknown element <{tag}> inside {}", out.what),
                ));
            }
            let Some(mut name) = named else {
                if tag == "texture" {
                    return Err(src.invalid(
                        child,
                        format!("<texture> inside {} needs a 'name'", out.what),
                    ));
                }
                return Err(
                    src.invalid(child, format!("property <{tag}> needs a 'name' attribute"))
                );
            };
            if src.legacy {
                name = snake_case(&name);
            }
            if out.props.iter().any(|p| p.name == name) {
                return Err(src.invalid(
                    child,
                    format!("property '{name}' is given twice in {}", out.what),
                ));
            }
            let value = Self::value(src, params, child, tag, &name)?;
            out.props.push(Prop {
                name,
                node: child,
                value,
                used: Cell::new(false),
            });
        }
        Ok(out)
    }

    /// The typed value of one property element `<tag name="name" ...>`.
    fn value(
        src: &Src<'a, 'i>,
        params: &Params,
        node: Node<'a, 'i>,
        tag: &str,
        name: &str,
    ) -> Result<Value<'a, 'i>, MitsubaError> {
        let bad = |v: &str, want: &str| {
            src.invalid(
                node,
                format!("<{tag} name=\"{name}\"> value '{v}' is not {want}"),
            )
        };
        Ok(match tag {
            "float" => {
                let v = required_attr(src, params, node, "value")?;
                Value::Float(finite_float(&v, &bad)?)
            }
            "integer" => {
                let v = required_attr(src, params, node, "value")?;
                Value::Integer(v.trim().parse::<i64>().map_err(|_| bad(&v, "an integer"))?)
            }
            "boolean" => {
                let v = required_attr(src, params, node, "value")?;
                match v.trim().to_ascii_lowercase().as_str() {
                    "true" | "1" => Value::Bool(true),
                    "false" | "0" => Value::Bool(false),
                    _ => return Err(bad(&v, "true or false")),
                }
            }
            "string" => Value::Str(required_attr(src, params, node, "value")?),
            "rgb" => {
                let v = required_attr(src, params, node, "value")?;
                let c = match numbers(&v).as_deref() {
                    Some([g]) => Vec3::splat(*g),
                    Some([r, g, b]) => Vec3::new(*r, *g, *b),
                    _ => return Err(bad(&v, "one or three numbers")),
                };
                if !c.is_finite() {
                    return Err(bad(&v, "finite"));
                }
                Value::Color(c)
            }
            "spectrum" => {
                if node.attribute("type").is_some() {
                    return Ok(Value::Texture(node));
                }
                Value::Spectrum(Self::spectrum_value(src, params, node, name)?)
            }
            "point" | "vector" => Value::Point(Self::point_value(src, params, node, &bad)?),
            "transform" => Value::Transform(transform(src, params, node)?),
            "texture" => Value::Texture(node),
            "ref" => Value::Ref(required_attr(src, params, node, "id")?),
            _ => return Err(src.invalid(node, format!("unknown property element <{tag}>"))),
        })
    }

    /// A `<spectrum name=...>` of a `value` (uniform or wavelength:value pairs) or a `filename`.
    fn spectrum_value(
        src: &Src<'a, 'i>,
        params: &Params,
        node: Node<'a, 'i>,
        name: &str,
    ) -> Result<Spectrum, MitsubaError> {
        let spectrum = match (
            attr(src, params, node, "value")?,
            attr(src, params, node, "filename")?,
        ) {
            (Some(v), None) => Spectrum::parse(&v),
            (None, Some(file)) => {
                let path = src.dir.join(&file);
                std::fs::read_to_string(&path)
                    .map_err(|e| format!("cannot read spectrum file '{}': {e}", path.display()))
                    .and_then(|text| {
                        Spectrum::from_spd(&text)
                            .map_err(|m| format!("spectrum file '{}': {m}", path.display()))
                    })
            }
            _ => Err("needs either a 'value' or a 'filename' attribute (not both)".into()),
        };
        spectrum.map_err(|m| src.invalid(node, format!("<spectrum name=\"{name}\"> {m}")))
    }

    /// A `<point>` or `<vector>` of a `value` (three finite numbers) or `x`, `y`, `z` (each 0 when absent).
    fn point_value(
        src: &Src<'a, 'i>,
        params: &Params,
        node: Node<'a, 'i>,
        bad: &dyn Fn(&str, &str) -> MitsubaError,
    ) -> Result<Vec3, MitsubaError> {
        if let Some(v) = attr(src, params, node, "value")? {
            return match numbers(&v).as_deref() {
                Some([a, b, c]) if a.is_finite() && b.is_finite() && c.is_finite() => {
                    Ok(Vec3::new(*a, *b, *c))
                }
                _ => Err(bad(&v, "three finite numbers")),
            };
        }
        let mut p = Vec3::ZERO;
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            if let Some(v) = attr(src, params, node, axis)? {
                p[i] = finite_float(&v, bad)?;
            }
        }
        Ok(p)
    }

    /// The property called `name`, marked as used.
    pub fn get(&self, name: &str) -> Option<&Prop<'a, 'i>> {
        let p = self.props.iter().find(|p| p.name == name)?;
        p.used.set(true);
        Some(p)
    }

    /// Marks properties as used without reading them (known but irrelevant to vlf).
    pub fn ignore(&self, names: &[&str]) {
        for n in names {
            let _ = self.get(n);
        }
    }

    /// Marks every property as used (for an object handled wholesale).
    pub fn ignore_all(&self) {
        for p in &self.props {
            p.used.set(true);
        }
    }

    fn wrong_type(&self, src: &Src, p: &Prop, want: &str) -> MitsubaError {
        src.invalid(
            p.node,
            format!(
                "property '{}' of {} must be {want}, not {}",
                p.name,
                self.what,
                p.value.kind()
            ),
        )
    }

    /// A float property (integers are accepted).
    pub fn float(
        &self,
        src: &Src,
        name: &str,
    ) -> Result<Option<(f32, Node<'a, 'i>)>, MitsubaError> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match p.value {
                Value::Float(f) => Ok(Some((f, p.node))),
                Value::Integer(i) => Ok(Some((i as f32, p.node))),
                _ => Err(self.wrong_type(src, p, "a float")),
            },
        }
    }

    /// An integer property.
    pub fn integer(
        &self,
        src: &Src,
        name: &str,
    ) -> Result<Option<(i64, Node<'a, 'i>)>, MitsubaError> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match p.value {
                Value::Integer(i) => Ok(Some((i, p.node))),
                _ => Err(self.wrong_type(src, p, "an integer")),
            },
        }
    }

    /// A boolean property.
    pub fn boolean(&self, src: &Src, name: &str, default: bool) -> Result<bool, MitsubaError> {
        match self.get(name) {
            None => Ok(default),
            Some(p) => match p.value {
                Value::Bool(b) => Ok(b),
                _ => Err(self.wrong_type(src, p, "a boolean")),
            },
        }
    }

    /// A string property.
    pub fn string(
        &self,
        src: &Src,
        name: &str,
    ) -> Result<Option<(String, Node<'a, 'i>)>, MitsubaError> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match &p.value {
                Value::Str(s) => Ok(Some((s.clone(), p.node))),
                _ => Err(self.wrong_type(src, p, "a string")),
            },
        }
    }

    /// A point or vector property.
    pub fn point(
        &self,
        src: &Src,
        name: &str,
    ) -> Result<Option<(Vec3, Node<'a, 'i>)>, MitsubaError> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match p.value {
                Value::Point(v) => Ok(Some((v, p.node))),
                _ => Err(self.wrong_type(src, p, "a point")),
            },
        }
    }

    /// A transform property (identity when absent).
    pub fn transform(
        &self,
        src: &Src,
        name: &str,
    ) -> Result<(Xform, Option<Node<'a, 'i>>), MitsubaError> {
        match self.get(name) {
            None => Ok((Xform::default(), None)),
            Some(p) => match p.value {
                Value::Transform(x) => Ok((x, Some(p.node))),
                _ => Err(self.wrong_type(src, p, "a transform")),
            },
        }
    }

    /// Names and elements of the properties nobody read.
    pub fn unused(&self) -> impl Iterator<Item = &Prop<'a, 'i>> {
        self.props.iter().filter(|p| !p.used.get())
    }
}
