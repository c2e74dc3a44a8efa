//! Mitsuba `<texture>`s read for real: `bitmap` and `checkerboard` loaded
//! into the scene's texture list, the reflectances that read them (and
//! blends of them), the uv parametrisation of the shape they lie on, and
//! the means that stand in for a texture where vlf reads one colour.

use super::parse::{Props, Src, Value, Xform};
use super::spectrum::Role;
use super::{Loader, MitsubaError, Named, Place};
use crate::scene::texture::{
    Bitmap, Filter, ObjectTextures, TexMap, Texture, TextureKind, UvMap, Wrap,
};
use crate::scene::Shape;
use glam::{Affine3A, Mat4, Vec2, Vec3};
use roxmltree::Node;

/// A texture as the loader found it: its index in the scene's list (none
/// when it was approximated away), its mean and how that was found.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Found {
    pub index: Option<u32>,
    pub mean: Vec3,
    pub how: String,
}

/// Which of a BSDF's channels read a texture.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Maps {
    pub kd: Option<TexMap>,
    pub ks: Option<TexMap>,
}

impl Maps {
    /// No texture.
    pub const NONE: Maps = Maps { kd: None, ks: None };

    /// Whether any channel is textured.
    pub fn any(&self) -> bool {
        self.kd.is_some() || self.ks.is_some()
    }
}

/// `to_uv` of a texture: the 2D affine part of Mitsuba's 4 x 4 transform.
fn to_uv(xf: &Xform) -> [f32; 6] {
    let m: Mat4 = xf.matrix;
    [
        m.x_axis.x, m.y_axis.x, m.w_axis.x, m.x_axis.y, m.y_axis.y, m.w_axis.y,
    ]
}

/// A string property among `choices` (the first is the default).
fn choice<'c>(
    src: &Src,
    props: &Props,
    name: &str,
    choices: &[&'c str],
) -> Result<&'c str, MitsubaError> {
    match props.string(src, name)? {
        None => Ok(choices[0]),
        Some((s, n)) => choices.iter().find(|c| **c == s).copied().ok_or_else(|| {
            src.invalid(
                n,
                format!("'{name}' is '{s}'; Mitsuba has {}", choices.join(", ")),
            )
        }),
    }
}

impl Loader<'_> {
    /// Reads a `<texture>`: a `bitmap` or `checkerboard` joins the scene's
    /// textures; any other plugin is approximated by 0.5 grey. An image
    /// that cannot be read is an error naming the texture's place and the
    /// file (0.5 grey, with a warning, when approximating).
    pub(super) fn texture<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<Found, MitsubaError> {
        let ty = super::parse::required_attr(src, &self.params, node, "type")?;
        let props = Props::parse(src, &self.params, node)?;
        let place = src.place(node);
        let what = format!("<texture type=\"{ty}\">");
        let grey = |how: String| Found {
            index: None,
            mean: Vec3::splat(0.5),
            how,
        };
        let (xf, _) = props.transform(src, "to_uv")?;
        let (kind, how) = match ty.as_str() {
            "bitmap" => {
                let (kind, how) = self.bitmap_texture(src, node, &props, &place, &what)?;
                let Some(kind) = kind else {
                    self.warn_unused(src, &props);
                    return Ok(grey(how));
                };
                (kind, how)
            }
            "checkerboard" => (
                TextureKind::Checkerboard {
                    color0: self.reflectance(src, &props, "color0", 0.4)?,
                    color1: self.reflectance(src, &props, "color1", 0.2)?,
                },
                "the mean of its two colours".to_string(),
            ),
            other => {
                self.approximate(
                    &place,
                    &what,
                    &format!("is a texture plugin '{other}' that vlf does not read"),
                    "0.5 grey",
                )?;
                props.ignore_all();
                return Ok(grey(format!("0.5 grey (texture type '{other}')")));
            }
        };
        self.warn_unused(src, &props);
        Ok(self.add_texture(kind, &xf, how))
    }

    /// Reads a `bitmap` texture's image (`filename`, `filter_type`, `wrap_mode`, `raw`):
    /// the texture and how its mean is named; no texture (0.5 grey, named so) when the
    /// image cannot be read and approximating.
    fn bitmap_texture<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
        place: &Place,
        what: &str,
    ) -> Result<(Option<TextureKind>, String), MitsubaError> {
        let (file, _) = props
            .string(src, "filename")?
            .ok_or_else(|| src.invalid(node, format!("{what} needs a 'filename'")))?;
        let filter = match choice(src, props, "filter_type", &["bilinear", "nearest"])? {
            "nearest" => Filter::Nearest,
            _ => Filter::Bilinear,
        };
        let wrap = match choice(src, props, "wrap_mode", &["repeat", "mirror", "clamp"])? {
            "mirror" => Wrap::Mirror,
            "clamp" => Wrap::Clamp,
            _ => Wrap::Repeat,
        };
        let raw = props.boolean(src, "raw", false)?;
        props.ignore(&["format", "accel"]);
        let path = src.dir.join(&file);
        match Bitmap::read(&path, raw) {
            Ok((width, height, texels)) => Ok((
                Some(TextureKind::Bitmap(Bitmap::new(
                    width, height, texels, filter, wrap,
                ))),
                format!("the mean of '{file}'"),
            )),
            Err(message) if !self.options.approximate => Err(MitsubaError::Texture {
                place: place.clone(),
                file: path.display().to_string(),
                message,
            }),
            Err(message) => {
                let problem = format!(
                    "reads '{}', which cannot be read ({message})",
                    path.display()
                );
                self.approximate(place, what, &problem, "0.5 grey")?;
                Ok((None, format!("0.5 grey ('{file}' could not be read)")))
            }
        }
    }

    /// Adds a texture read from `<texture>` to the scene's (a bitmap's texels clamped to
    /// [0, 1]); what the texture stands for.
    fn add_texture(&mut self, kind: TextureKind, xf: &Xform, how: String) -> Found {
        let mut texture = Texture {
            kind,
            to_uv: to_uv(xf),
        };
        if let TextureKind::Bitmap(b) = &mut texture.kind {
            // A reflectance: Mitsuba's RGB variants clamp it to [0, 1].
            for t in &mut b.texels {
                *t = t.clamp(Vec3::ZERO, Vec3::ONE);
            }
        }
        let mean = texture.mean();
        self.textures.push(texture);
        Found {
            index: Some(self.textures.len() as u32 - 1),
            mean,
            how,
        }
    }

    /// A reflectance that may be a texture (`<texture>` inside, or a `<ref>`
    /// to one): its mean, and the map that reads it.
    pub(super) fn reflectance_map<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        name: &str,
        default: f32,
    ) -> Result<(Vec3, Option<TexMap>), MitsubaError> {
        let found = match props.get(name).map(|p| &p.value) {
            Some(Value::Texture(node))
                if !super::bsdf::is_spectrum_plugin(src, &self.params, *node)? =>
            {
                self.texture(src, *node)?
            }
            Some(Value::Ref(id)) => match self.named.get(id) {
                Some(Named::Texture(found)) => found.clone(),
                _ => return Ok((self.reflectance(src, props, name, default)?, None)),
            },
            _ => return Ok((self.reflectance(src, props, name, default)?, None)),
        };
        Ok((found.mean, found.index.map(TexMap::of)))
    }

    /// The map of a channel `(1 - w) a + w b` blended from two BSDFs (their
    /// `channel`: map and mean); two textures are approximated by the first
    /// texture and the second's mean.
    pub(super) fn blend_maps(
        &mut self,
        place: &Place,
        what: &str,
        w: f32,
        (a, b): (&super::bsdf::BsdfInfo, &super::bsdf::BsdfInfo),
        channel: impl Fn(&super::bsdf::BsdfInfo) -> (Option<TexMap>, Vec3),
    ) -> Result<Option<TexMap>, MitsubaError> {
        let ((a, a_mean), (b, b_mean)) = (channel(a), channel(b));
        Ok(match (a, b) {
            (None, None) => None,
            (Some(a), None) => Some(a.then(Vec3::splat(1.0 - w), w * b_mean)),
            (None, Some(b)) => Some(b.then(Vec3::splat(w), (1.0 - w) * a_mean)),
            (Some(a), Some(_)) => {
                self.approximate(
                    place,
                    what,
                    "blends two textures in one channel",
                    "the first texture blended with the second's mean",
                )?;
                Some(a.then(Vec3::splat(1.0 - w), w * b_mean))
            }
        })
    }

    /// The mean of a texture, and how it was found.
    pub(super) fn texture_mean<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<(Vec3, String), MitsubaError> {
        let ty = super::parse::attr(src, &self.params, node, "type")?.unwrap_or_default();
        let props = Props::parse(src, &self.params, node)?;
        props.ignore_all();
        Ok(match ty.as_str() {
            "bitmap" => {
                let Some((file, _)) = props.string(src, "filename")? else {
                    return Ok((
                        Vec3::splat(0.5),
                        "0.5 grey (bitmap without filename)".into(),
                    ));
                };
                let path = src.dir.join(&file);
                match crate::image::Image::load(&path) {
                    Ok(img) if !img.pixels.is_empty() => {
                        let sum: Vec3 = img.pixels.iter().copied().sum();
                        let mean = sum / img.pixels.len() as f32;
                        if mean.is_finite() {
                            (mean.max(Vec3::ZERO), format!("the mean of '{file}'"))
                        } else {
                            (
                                Vec3::splat(0.5),
                                format!("0.5 grey ('{file}' has non-finite pixels)"),
                            )
                        }
                    }
                    _ => (
                        Vec3::splat(0.5),
                        format!("0.5 grey ('{file}' could not be read)"),
                    ),
                }
            }
            "checkerboard" => {
                let c0 = self.color(src, &props, "color0", 0.4, Role::Reflectance)?;
                let c1 = self.color(src, &props, "color1", 0.2, Role::Reflectance)?;
                (0.5 * (c0 + c1), "the mean of its two colours".into())
            }
            _ => (Vec3::splat(0.5), format!("0.5 grey (texture type '{ty}')")),
        })
    }

    /// The uv parametrisation of a Mitsuba shape `ty` placed by `xf` (a
    /// sphere's `center` and `radius` folded in), and a mesh's vertex uvs.
    pub(super) fn object_textures(
        maps: Maps,
        ty: &str,
        xf: &Xform,
        shape: &Shape,
        vertex_uvs: Vec<Vec2>,
    ) -> (ObjectTextures, Vec<Vec2>) {
        let to_local = Affine3A::from_mat4(xf.matrix).inverse();
        let (uv, vertex_uvs) = match (ty, shape) {
            ("rectangle", _) => (UvMap::Rectangle(to_local), Vec::new()),
            ("sphere", Shape::Sphere { center, .. }) => {
                let l = xf.linear();
                let to_local =
                    Affine3A::from_mat3(l.inverse()) * Affine3A::from_translation(-*center);
                (UvMap::Sphere(to_local), Vec::new())
            }
            ("disk", _) => (UvMap::Disk(to_local), Vec::new()),
            ("cylinder", _) => (UvMap::Cylinder(to_local), Vec::new()),
            ("cube", _) => (UvMap::Triangles, super::mesh::cube_uvs()),
            _ => (UvMap::Triangles, vertex_uvs),
        };
        let textures = ObjectTextures {
            kd: maps.kd,
            ks: maps.ks,
            uv,
        };
        (textures, vertex_uvs)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{load_str, LoadOptions, MitsubaError};
    use crate::scene::texture::{TextureKind, UvMap};
    use glam::{Vec2, Vec3};
    use std::path::Path;

    /// Mitsuba 3's `cube`: per vertex, position and uv (its faces in order
    /// -y, +y, +x, +z, -x, -z, four vertices each), as `mi.load_dict` gives them.
    const MITSUBA_CUBE: [([f32; 3], [f32; 2]); 24] = [
        ([1., -1., -1.], [0., 1.]),
        ([1., -1., 1.], [1., 1.]),
        ([-1., -1., 1.], [1., 0.]),
        ([-1., -1., -1.], [0., 0.]),
        ([1., 1., -1.], [0., 1.]),
        ([-1., 1., -1.], [1., 1.]),
        ([-1., 1., 1.], [1., 0.]),
        ([1., 1., 1.], [0., 0.]),
        ([1., -1., -1.], [0., 1.]),
        ([1., 1., -1.], [1., 1.]),
        ([1., 1., 1.], [1., 0.]),
        ([1., -1., 1.], [0., 0.]),
        ([1., -1., 1.], [0., 1.]),
        ([1., 1., 1.], [1., 1.]),
        ([-1., 1., 1.], [1., 0.]),
        ([-1., -1., 1.], [0., 0.]),
        ([-1., -1., 1.], [0., 1.]),
        ([-1., 1., 1.], [1., 1.]),
        ([-1., 1., -1.], [1., 0.]),
        ([-1., -1., -1.], [0., 0.]),
        ([1., 1., -1.], [0., 1.]),
        ([1., -1., -1.], [1., 1.]),
        ([-1., -1., -1.], [1., 0.]),
        ([-1., 1., -1.], [0., 0.]),
    ];

    #[test]
    fn cube_uvs_are_mitsubas() {
        let cube = super::super::mesh::cube();
        let normals = cube.normals.clone().expect("normals");
        let uvs = super::super::mesh::cube_uvs();
        let faces = [-Vec3::Y, Vec3::Y, Vec3::X, Vec3::Z, -Vec3::X, -Vec3::Z];
        for (i, (p, uv)) in MITSUBA_CUBE.iter().enumerate() {
            let (p, n) = (Vec3::from_array(*p), faces[i / 4]);
            let v = (0..24)
                .find(|&v| cube.positions[v] == p && normals[v] == n)
                .expect("vlf's cube has the vertex");
            assert_eq!(uvs[v], Vec2::from_array(*uv), "vertex {p} of face {n}");
        }
    }

    fn load(xml: &str, approximate: bool) -> Result<super::super::LoadedScene, MitsubaError> {
        let options = LoadOptions {
            approximate,
            ..Default::default()
        };
        load_str(xml, "t.xml", Path::new("."), &options)
    }

    #[test]
    fn a_missing_image_names_the_texture_and_the_file() {
        let xml = r#"<scene version="3.0.0">
<shape type="rectangle">
  <bsdf type="diffuse">
    <texture type="bitmap" name="reflectance"><string name="filename" value="no/such.png"/></texture>
  </bsdf>
</shape></scene>"#;
        let err = load(xml, false).unwrap_err().to_string();
        assert!(err.starts_with("t.xml:4:5: texture file '"), "{err}");
        assert!(err.contains("no/such.png"), "{err}");
        let loaded = load(xml, true).expect("approximated");
        assert_eq!(loaded.warnings.len(), 1, "{:?}", loaded.warnings);
        assert!(loaded.warnings[0].starts_with("t.xml:4:5: <texture type=\"bitmap\">"));
        assert!(loaded.warnings[0].ends_with("approximated by 0.5 grey"));
        assert_eq!(loaded.scene.objects[0].material.kd, Vec3::splat(0.5));
        assert!(loaded.scene.textures.is_empty());
    }

    #[test]
    fn textures_reach_blends_mirrors_two_sided_and_refs() {
        let xml = r#"<scene version="3.0.0">
<texture type="checkerboard" id="c"><rgb name="color0" value="0.8"/><rgb name="color1" value="0.2"/></texture>
<shape type="sphere"><bsdf type="twosided"><bsdf type="diffuse"><ref name="reflectance" id="c"/></bsdf></bsdf></shape>
<shape type="rectangle"><bsdf type="blendbsdf"><float name="weight" value="0.25"/>
  <bsdf type="diffuse"><rgb name="reflectance" value="0.4"/></bsdf>
  <bsdf type="conductor"><string name="material" value="none"/><ref name="specular_reflectance" id="c"/></bsdf>
</bsdf></shape>
<shape type="disk"><bsdf type="diffuse"><rgb name="reflectance" value="0.3"/></bsdf></shape>
</scene>"#;
        let s = load(xml, false).expect("loads").scene;
        let t = &s.textures;
        assert_eq!(t.textures.len(), 1);
        assert!(matches!(
            t.textures[0].kind,
            TextureKind::Checkerboard { .. }
        ));
        let sphere = t.objects[0].expect("sphere textured");
        assert!(matches!(sphere.uv, UvMap::Sphere(_)));
        assert_eq!(sphere.kd.expect("kd").texture, 0);
        assert!(s.objects[0].two_sided);
        assert_eq!(s.objects[0].material.kd, Vec3::splat(0.5));
        let rect = t.objects[1].expect("rectangle textured");
        assert!(rect.kd.is_none());
        let ks = rect.ks.expect("ks");
        assert_eq!((ks.scale, ks.offset), (Vec3::splat(0.25), Vec3::ZERO));
        assert!(t.objects[2].is_none());
    }

    #[test]
    fn textures_nobody_reads_are_dropped() {
        let xml = r#"<scene version="3.0.0">
<texture type="checkerboard" id="unused"/>
<texture type="checkerboard" id="c"><rgb name="color0" value="0.9"/></texture>
<shape type="rectangle"><bsdf type="diffuse"><ref name="reflectance" id="c"/></bsdf></shape>
</scene>"#;
        let t = load(xml, false).expect("loads").scene.textures;
        assert_eq!(t.textures.len(), 1);
        let kd = t.objects[0].expect("textured").kd.expect("kd");
        assert_eq!(kd.texture, 0);
        let TextureKind::Checkerboard { color0, .. } = t.textures[0].kind else {
            panic!("a checkerboard");
        };
        assert_eq!(color0, Vec3::splat(0.9));
    }
}
