//! Textures as Mitsuba 3 evaluates them (`bitmap`, `checkerboard`) and the
//! UV parametrisations of its shapes; [`crate::field::textures`] puts them on a field's
//! primitives and elements, [`crate::fieldfile::textures`] stores them in the field file.
//!
//! Conventions, checked against Mitsuba 3.9 (`scalar_rgb`): uv `(0, 0)` is
//! the *top-left* of a bitmap (its first row in the file) and `v` runs down
//! the rows; texel `(i, j)` has its centre at `((i + 0.5) / w, (j + 0.5) / h)`;
//! bilinear filtering wraps both neighbours; a checkerboard is `color0`
//! where `u mod 1 < 1/2` and `v mod 1 < 1/2` agree, else `color1`; `to_uv`
//! is applied to the uv before either is read.

use glam::{Affine3A, Vec2, Vec3};
use std::path::Path;

/// How a bitmap is read between texel centres (Mitsuba's `filter_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    /// Bilinear between the four nearest texel centres (the default).
    Bilinear,
    /// The texel the uv falls in.
    Nearest,
}

/// What a bitmap holds outside `[0, 1]^2` (Mitsuba's `wrap_mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wrap {
    /// Tiled (the default).
    Repeat,
    /// Tiled, every other tile mirrored.
    Mirror,
    /// The edge texels extended.
    Clamp,
}

impl Wrap {
    /// The texel index `i` stands for in a row (or column) of `n` texels.
    #[inline]
    pub fn index(self, i: i64, n: u32) -> u32 {
        let n = n as i64;
        (match self {
            Wrap::Repeat => i.rem_euclid(n),
            Wrap::Mirror => {
                let m = i.rem_euclid(2 * n);
                if m >= n {
                    2 * n - 1 - m
                } else {
                    m
                }
            }
            Wrap::Clamp => i.clamp(0, n - 1),
        }) as u32
    }
}

/// A bitmap of linear RGB texels, row 0 at the top (uv `v = 0`).
#[derive(Debug, Clone, PartialEq)]
pub struct Bitmap {
    /// Texels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width * height` linear RGB texels, row by row from the top.
    pub texels: Vec<Vec3>,
    /// Filter between texels.
    pub filter: Filter,
    /// Wrap mode outside `[0, 1]^2`.
    pub wrap: Wrap,
}

impl Bitmap {
    /// A bitmap of `width * height` texels (row by row from the top).
    pub fn new(width: u32, height: u32, texels: Vec<Vec3>, filter: Filter, wrap: Wrap) -> Self {
        Bitmap {
            width,
            height,
            texels,
            filter,
            wrap,
        }
    }

    /// Texel `(i, j)` after wrapping.
    #[inline]
    fn texel(&self, i: i64, j: i64) -> Vec3 {
        let x = self.wrap.index(i, self.width);
        let y = self.wrap.index(j, self.height);
        self.texels[(y * self.width + x) as usize]
    }

    /// The bitmap's value at `uv`.
    pub fn eval(&self, uv: Vec2) -> Vec3 {
        let p = uv * Vec2::new(self.width as f32, self.height as f32);
        match self.filter {
            Filter::Nearest => self.texel(p.x.floor() as i64, p.y.floor() as i64),
            Filter::Bilinear => {
                let q = p - Vec2::splat(0.5);
                let f = q.floor();
                let (t, i, j) = (q - f, f.x as i64, f.y as i64);
                let top = self.texel(i, j).lerp(self.texel(i + 1, j), t.x);
                let bottom = self.texel(i, j + 1).lerp(self.texel(i + 1, j + 1), t.x);
                top.lerp(bottom, t.y)
            }
        }
    }

    /// Reads an image file: PNG or JPEG (8 or 16 bits; decoded from sRGB
    /// to linear unless `raw`, as Mitsuba does), OpenEXR or Radiance HDR
    /// (linear, `raw` has no effect). The error says what is wrong, without
    /// the path.
    pub fn read(path: &Path, raw: bool) -> Result<(u32, u32, Vec<Vec3>), String> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let (w, h, texels) = if ext == "exr" {
            let img = crate::image::Image::load(path).map_err(|e| match e {
                crate::image::ImageError::Codec { message, .. } => message,
                other => other.to_string(),
            })?;
            (img.width, img.height, img.pixels)
        } else {
            let img = image::open(path).map_err(|e| e.to_string())?.to_rgb32f();
            let (w, h) = img.dimensions();
            let linear = raw || ext == "hdr";
            let decode = |c: f32| if linear { c } else { srgb_decode(c) };
            let texels = img
                .pixels()
                .map(|p| Vec3::new(decode(p[0]), decode(p[1]), decode(p[2])))
                .collect();
            (w, h, texels)
        };
        if w == 0 || h == 0 {
            return Err("the image is empty".into());
        }
        if let Some(i) = texels.iter().position(|t: &Vec3| !t.is_finite()) {
            return Err(format!(
                "texel ({}, {}) is not finite",
                i as u32 % w,
                i as u32 / w
            ));
        }
        Ok((w, h, texels))
    }
}

/// The sRGB transfer function inverted: an encoded value in `[0, 1]` to linear.
pub fn srgb_decode(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// What a texture is.
#[derive(Debug, Clone, PartialEq)]
pub enum TextureKind {
    /// An image.
    Bitmap(Bitmap),
    /// Mitsuba's `checkerboard`: a 2 x 2 pattern per unit square of uv.
    Checkerboard {
        /// Where `u mod 1 < 1/2` and `v mod 1 < 1/2` agree.
        color0: Vec3,
        /// Elsewhere.
        color1: Vec3,
    },
}

/// A texture with its `to_uv` transform.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// The pattern.
    pub kind: TextureKind,
    /// `to_uv` as the rows of a 2 x 3 affine map: `uv' = [m0 m1 m2; m3 m4 m5] (u, v, 1)`.
    pub to_uv: [f32; 6],
}

/// The identity `to_uv`.
pub const IDENTITY_UV: [f32; 6] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

impl Texture {
    /// The texture's value at surface uv `uv`.
    pub fn eval(&self, uv: Vec2) -> Vec3 {
        let m = &self.to_uv;
        let uv = Vec2::new(
            m[0] * uv.x + m[1] * uv.y + m[2],
            m[3] * uv.x + m[4] * uv.y + m[5],
        );
        match &self.kind {
            TextureKind::Bitmap(b) => b.eval(uv),
            TextureKind::Checkerboard { color0, color1 } => {
                let low_u = uv.x - uv.x.floor() < 0.5;
                let low_v = uv.y - uv.y.floor() < 0.5;
                if low_u == low_v {
                    *color0
                } else {
                    *color1
                }
            }
        }
    }

    /// The mean value over a unit square of uv (what Mitsuba's `mean()` gives).
    pub fn mean(&self) -> Vec3 {
        match &self.kind {
            TextureKind::Bitmap(b) => {
                b.texels.iter().copied().sum::<Vec3>() / b.texels.len().max(1) as f32
            }
            TextureKind::Checkerboard { color0, color1 } => 0.5 * (*color0 + *color1),
        }
    }

    /// Bytes the texture holds in memory.
    pub fn bytes(&self) -> u64 {
        std::mem::size_of::<Texture>() as u64
            + match &self.kind {
                TextureKind::Bitmap(b) => std::mem::size_of_val(b.texels.as_slice()) as u64,
                TextureKind::Checkerboard { .. } => 0,
            }
    }

    /// Checks sizes and values; returns what is wrong, if anything.
    pub fn check(&self) -> Result<(), String> {
        if !self.to_uv.iter().all(|x| x.is_finite()) {
            return Err("to_uv is not finite".into());
        }
        match &self.kind {
            TextureKind::Bitmap(b) => {
                if b.width == 0 || b.height == 0 {
                    return Err("bitmap is empty".into());
                }
                if b.texels.len() as u64 != b.width as u64 * b.height as u64 {
                    return Err(format!(
                        "bitmap holds {} texels, not {} x {}",
                        b.texels.len(),
                        b.width,
                        b.height
                    ));
                }
                if !b
                    .texels
                    .iter()
                    .all(|t| t.is_finite() && t.min_element() >= 0.0)
                {
                    return Err("bitmap has a negative or non-finite texel".into());
                }
            }
            TextureKind::Checkerboard { color0, color1 } => {
                if !(color0.is_finite() && color1.is_finite())
                    || color0.min_element() < 0.0
                    || color1.min_element() < 0.0
                {
                    return Err("checkerboard colour is negative or non-finite".into());
                }
            }
        }
        Ok(())
    }
}

/// A material channel read from a texture: `scale * texture(uv) + offset`,
/// clamped to `[0, 1]` (a reflectance). Mixing BSDFs (`blendbsdf`) and
/// Fresnel factors (`plastic`, named conductors) fold into `scale` and `offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TexMap {
    /// Index of the texture in its scene's (or field's) list.
    pub texture: u32,
    /// Factor on the texture's value.
    pub scale: Vec3,
    /// Added after the factor.
    pub offset: Vec3,
}

impl TexMap {
    /// The texture alone.
    pub fn of(texture: u32) -> Self {
        TexMap {
            texture,
            scale: Vec3::ONE,
            offset: Vec3::ZERO,
        }
    }

    /// This map scaled by `s` (per channel), then `add` added.
    pub fn then(self, s: Vec3, add: Vec3) -> Self {
        TexMap {
            texture: self.texture,
            scale: self.scale * s,
            offset: self.offset * s + add,
        }
    }

    /// The channel's value where the uv is `uv`.
    #[inline]
    pub fn value(&self, textures: &[Texture], uv: Vec2) -> Vec3 {
        (self.scale * textures[self.texture as usize].eval(uv) + self.offset)
            .clamp(Vec3::ZERO, Vec3::ONE)
    }
}

/// How a shape's surface points map to uv, as Mitsuba parametrises it.
/// Analytic shapes carry their world-to-object transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UvMap {
    /// Per-corner uvs of each triangle, interpolated barycentrically (a
    /// mesh without texture coordinates has Mitsuba's `(0,0), (1,0), (0,1)`).
    Triangles,
    /// `rectangle`: object `[-1, 1]^2` to `[0, 1]^2`.
    Rectangle(Affine3A),
    /// `sphere` (object space: the unit sphere at the origin): `u = phi / 2pi`, `v = theta / pi`.
    Sphere(Affine3A),
    /// `disk`: `u = r`, `v = phi / 2pi`.
    Disk(Affine3A),
    /// `cylinder` (object space: radius 1, z in [0, 1]): `u = phi / 2pi`, `v = z`.
    Cylinder(Affine3A),
}

/// `atan2(y, x) / 2pi` in `[0, 1)`.
fn turn(y: f32, x: f32) -> f32 {
    let a = y.atan2(x);
    let a = if a < 0.0 {
        a + std::f32::consts::TAU
    } else {
        a
    };
    a / std::f32::consts::TAU
}

impl UvMap {
    /// The uv of world point `p` on an analytic shape (`None` for [`UvMap::Triangles`]).
    pub fn analytic(&self, p: Vec3) -> Option<Vec2> {
        Some(match self {
            UvMap::Triangles => return None,
            UvMap::Rectangle(to_local) => {
                let l = to_local.transform_point3(p);
                Vec2::new(0.5 * (l.x + 1.0), 0.5 * (l.y + 1.0))
            }
            UvMap::Sphere(to_local) => {
                let d = to_local.transform_point3(p).normalize_or_zero();
                Vec2::new(
                    turn(d.y, d.x),
                    d.z.clamp(-1.0, 1.0).acos() * std::f32::consts::FRAC_1_PI,
                )
            }
            UvMap::Disk(to_local) => {
                let l = to_local.transform_point3(p);
                Vec2::new(l.x.hypot(l.y), turn(l.y, l.x))
            }
            UvMap::Cylinder(to_local) => {
                let l = to_local.transform_point3(p);
                Vec2::new(turn(l.y, l.x), l.z)
            }
        })
    }
}

/// The uv at `p` in the plane of triangle `corners` whose corners have `uvs`
/// (barycentric weights, extended linearly beyond the edges).
#[inline]
pub fn triangle_uv(corners: [Vec3; 3], uvs: [Vec2; 3], p: Vec3) -> Vec2 {
    let [a, b, c] = corners;
    let area = (b - a).cross(c - a);
    let inv = 1.0 / area.length_squared();
    let wa = (c - b).cross(p - b).dot(area) * inv;
    let wb = (a - c).cross(p - c).dot(area) * inv;
    uvs[0] * wa + uvs[1] * wb + uvs[2] * (1.0 - wa - wb)
}

/// The uvs of a mesh triangle's corners `triangle` from its mesh's vertex
/// uvs; without any, Mitsuba's `(0, 0), (1, 0), (0, 1)` (uv = barycentrics).
pub fn corner_uvs(vertex_uvs: &[Vec2], triangle: [u32; 3]) -> [Vec2; 3] {
    if vertex_uvs.is_empty() {
        [Vec2::ZERO, Vec2::X, Vec2::Y]
    } else {
        triangle.map(|v| vertex_uvs[v as usize])
    }
}

/// A shape's textured channels and uv parametrisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectTextures {
    /// The diffuse reflectance, if textured.
    pub kd: Option<TexMap>,
    /// The specular reflectance, if textured.
    pub ks: Option<TexMap>,
    /// How its points map to uv.
    pub uv: UvMap,
}

impl ObjectTextures {
    /// Its textured channels' maps.
    pub fn maps_mut(&mut self) -> impl Iterator<Item = &mut TexMap> {
        [self.kd.as_mut(), self.ks.as_mut()].into_iter().flatten()
    }

    /// The diffuse and specular reflectances `(kd, ks)` with its textured
    /// channels read at `uv` (the others as given).
    #[inline]
    pub fn read(&self, textures: &[Texture], (kd, ks): (Vec3, Vec3), uv: Vec2) -> (Vec3, Vec3) {
        let channel = |m: &Option<TexMap>, base: Vec3| m.map_or(base, |m| m.value(textures, uv));
        (channel(&self.kd, kd), channel(&self.ks, ks))
    }
}

/// A scene's textures: the images and patterns, and per object what reads
/// them (empty lists for a scene without textures).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneTextures {
    /// The textures, shared by the objects that use them.
    pub textures: Vec<Texture>,
    /// Per object (all objects, or none): its textured channels.
    pub objects: Vec<Option<ObjectTextures>>,
    /// Per object (as `objects`): a mesh's per-vertex uvs, empty for none.
    pub vertex_uvs: Vec<Vec<Vec2>>,
}

impl SceneTextures {
    /// Whether no object is textured.
    pub fn is_empty(&self) -> bool {
        self.objects.iter().all(|o| o.is_none())
    }

    /// Drops the textures no object reads (a top-level `<texture>` nobody
    /// refers to), renumbering the maps of the rest.
    pub fn drop_unread(&mut self) {
        let mut read = vec![false; self.textures.len()];
        for m in self
            .objects
            .iter_mut()
            .flatten()
            .flat_map(ObjectTextures::maps_mut)
        {
            read[m.texture as usize] = true;
        }
        let mut new_index = Vec::with_capacity(read.len());
        let mut kept = 0u32;
        for &r in &read {
            new_index.push(kept);
            kept += r as u32;
        }
        for m in self
            .objects
            .iter_mut()
            .flatten()
            .flat_map(ObjectTextures::maps_mut)
        {
            m.texture = new_index[m.texture as usize];
        }
        let mut r = read.iter();
        self.textures
            .retain(|_| *r.next().expect("one flag per texture"));
    }

    /// Checks the textures and that every map names one; what is wrong, if anything.
    pub fn check(&self, objects: usize) -> Result<(), String> {
        for (i, t) in self.textures.iter().enumerate() {
            t.check().map_err(|e| format!("texture {i}: {e}"))?;
        }
        if self.objects.is_empty() {
            return Ok(());
        }
        if self.objects.len() != objects || self.vertex_uvs.len() != objects {
            return Err(format!(
                "textures are given for {} objects, the scene has {objects}",
                self.objects.len()
            ));
        }
        for (i, o) in self.objects.iter().enumerate() {
            let maps = o.iter().flat_map(|o| [o.kd, o.ks]).flatten();
            for m in maps {
                if m.texture as usize >= self.textures.len() {
                    return Err(format!(
                        "object {i} reads texture {}, which is not there",
                        m.texture
                    ));
                }
                if !(m.scale.is_finite() && m.offset.is_finite()) {
                    return Err(format!("object {i}: a texture's factor is not finite"));
                }
            }
            if !self.vertex_uvs[i].iter().all(|uv| uv.is_finite()) {
                return Err(format!("object {i}: a vertex uv is not finite"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
