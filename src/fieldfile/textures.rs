//! The field file's textures section (format version 3): the textures, each
//! object's textured channels and uv map, and the triangles' corner uvs,
//! encoded into one byte block and checked in full when read back.

use super::block::{In, Out};
use crate::field::textures::FieldTextures;
use crate::scene::texture::{
    Bitmap, Filter, ObjectTextures, TexMap, Texture, TextureKind, UvMap, Wrap,
};
use glam::{Affine3A, Mat3A, Vec2, Vec3A};

/// Encodes the textures section (without the length the file puts before it).
pub fn encode(t: &FieldTextures) -> Vec<u8> {
    let mut o = Out(Vec::new());
    o.u32(t.textures.len() as u32);
    for tex in &t.textures {
        match &tex.kind {
            TextureKind::Bitmap(b) => {
                o.u32(0);
                o.f32s(&tex.to_uv);
                o.u32(b.width);
                o.u32(b.height);
                o.u32(b.filter as u32);
                o.u32(b.wrap as u32);
                for texel in &b.texels {
                    o.f32s(&texel.to_array());
                }
            }
            TextureKind::Checkerboard { color0, color1 } => {
                o.u32(1);
                o.f32s(&tex.to_uv);
                o.f32s(&color0.to_array());
                o.f32s(&color1.to_array());
            }
        }
    }
    o.u32(t.objects.len() as u32);
    for obj in &t.objects {
        let Some(obj) = obj else {
            o.u32(0);
            continue;
        };
        o.u32(1 | (obj.kd.is_some() as u32) << 1 | (obj.ks.is_some() as u32) << 2);
        for m in [obj.kd, obj.ks].into_iter().flatten() {
            o.u32(m.texture);
            o.f32s(&m.scale.to_array());
            o.f32s(&m.offset.to_array());
        }
        let (kind, xf) = match obj.uv {
            UvMap::Triangles => (0, None),
            UvMap::Rectangle(x) => (1, Some(x)),
            UvMap::Sphere(x) => (2, Some(x)),
            UvMap::Disk(x) => (3, Some(x)),
            UvMap::Cylinder(x) => (4, Some(x)),
        };
        o.u32(kind);
        if let Some(x) = xf {
            o.f32s(&x.to_cols_array());
        }
    }
    o.u32(t.prim_uvs.len() as u32);
    for uvs in &t.prim_uvs {
        for uv in uvs {
            o.f32s(&uv.to_array());
        }
    }
    o.0
}

fn read_texture(r: &mut In, index: usize) -> Result<Texture, String> {
    let kind = r.u32()?;
    let mut to_uv = [0.0; 6];
    for v in &mut to_uv {
        *v = r.f32()?;
    }
    let kind = match kind {
        0 => {
            let (width, height) = (r.u32()?, r.u32()?);
            let filter = match r.u32()? {
                0 => Filter::Bilinear,
                1 => Filter::Nearest,
                f => return Err(format!("texture {index}: unknown filter {f}")),
            };
            let wrap = match r.u32()? {
                0 => Wrap::Repeat,
                1 => Wrap::Mirror,
                2 => Wrap::Clamp,
                w => return Err(format!("texture {index}: unknown wrap mode {w}")),
            };
            let texels = width as u64 * height as u64;
            if texels == 0 || texels.saturating_mul(12) > r.left() as u64 {
                return Err(format!(
                    "texture {index}: a {width} x {height} bitmap does not fit the bytes left"
                ));
            }
            let texels = (0..texels).map(|_| r.vec3()).collect::<Result<_, _>>()?;
            TextureKind::Bitmap(Bitmap::new(width, height, texels, filter, wrap))
        }
        1 => TextureKind::Checkerboard {
            color0: r.vec3()?,
            color1: r.vec3()?,
        },
        k => return Err(format!("texture {index}: unknown kind {k}")),
    };
    let texture = Texture { kind, to_uv };
    texture
        .check()
        .map_err(|e| format!("texture {index}: {e}"))?;
    Ok(texture)
}

fn read_object(
    r: &mut In,
    index: usize,
    textures: usize,
) -> Result<Option<ObjectTextures>, String> {
    let flags = r.u32()?;
    if flags == 0 {
        return Ok(None);
    }
    if flags & !7 != 0 || flags & 1 == 0 {
        return Err(format!("object {index}: bad texture flags {flags:#x}"));
    }
    let mut map = |on: bool| -> Result<Option<TexMap>, String> {
        if !on {
            return Ok(None);
        }
        let texture = r.u32()?;
        if texture as usize >= textures {
            return Err(format!(
                "object {index} reads texture {texture}, the file holds {textures}"
            ));
        }
        Ok(Some(TexMap {
            texture,
            scale: r.vec3()?,
            offset: r.vec3()?,
        }))
    };
    let kd = map(flags & 2 != 0)?;
    let ks = map(flags & 4 != 0)?;
    let kind = r.u32()?;
    let mut xf = || -> Result<Affine3A, String> {
        let mut c = [0.0f32; 12];
        for v in &mut c {
            *v = r.f32()?;
        }
        Ok(Affine3A {
            matrix3: Mat3A::from_cols(
                Vec3A::from_slice(&c[0..3]),
                Vec3A::from_slice(&c[3..6]),
                Vec3A::from_slice(&c[6..9]),
            ),
            translation: Vec3A::from_slice(&c[9..12]),
        })
    };
    let uv = match kind {
        0 => UvMap::Triangles,
        1 => UvMap::Rectangle(xf()?),
        2 => UvMap::Sphere(xf()?),
        3 => UvMap::Disk(xf()?),
        4 => UvMap::Cylinder(xf()?),
        k => return Err(format!("object {index}: unknown uv map {k}")),
    };
    Ok(Some(ObjectTextures { kd, ks, uv }))
}

/// Decodes a textures section for a field of `objects` materials and
/// `primitives` primitives; every count, kind, index and number is checked.
pub fn decode(bytes: &[u8], objects: usize, primitives: usize) -> Result<FieldTextures, String> {
    let mut r = In::new(bytes, "textures");
    let count = r.count(28, "textures")?;
    let textures = (0..count)
        .map(|i| read_texture(&mut r, i))
        .collect::<Result<Vec<_>, _>>()?;
    let n = r.count(4, "objects")?;
    if n != 0 && n != objects {
        return Err(format!(
            "textures section covers {n} objects, the field has {objects}"
        ));
    }
    let per_object = (0..n)
        .map(|i| read_object(&mut r, i, textures.len()))
        .collect::<Result<Vec<_>, _>>()?;
    let p = r.count(24, "triangle uvs")?;
    if p != 0 && p != primitives {
        return Err(format!(
            "textures section has uvs for {p} primitives, the field has {primitives}"
        ));
    }
    let mut prim_uvs = Vec::with_capacity(p);
    for _ in 0..p {
        let mut uvs = [Vec2::ZERO; 3];
        for uv in &mut uvs {
            *uv = Vec2::new(r.f32()?, r.f32()?);
        }
        prim_uvs.push(uvs);
    }
    r.finish()?;
    Ok(FieldTextures {
        textures,
        objects: per_object,
        prim_uvs,
        element_kd: Vec::new(),
    })
}
