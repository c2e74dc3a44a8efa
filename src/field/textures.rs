//! Textures on a field's primitives: the uv of a point on a primitive, the
//! material the eye reads at a hit, and each diffuse element's albedo, the
//! texture's mean over the surface patch the element stands for.

use super::FieldGeometry;
use crate::field::primitive::{PrimKind, Primitive};
use crate::scene::texture::{triangle_uv, ObjectTextures, TexMap, Texture, UvMap};
use crate::scene::{Material, Scene, Shape};
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// Samples per side of an element's footprint when its mean albedo is found
/// (`FOOTPRINT^2` texture reads per textured element).
pub const FOOTPRINT: usize = 16;

/// A field's textures (all lists empty when the scene has none).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FieldTextures {
    /// The textures.
    pub textures: Vec<Texture>,
    /// Per object (all objects, or none): its textured channels.
    pub objects: Vec<Option<ObjectTextures>>,
    /// Per primitive (all, or none when no textured object is a mesh): the
    /// uvs of a triangle's corners (zero for other primitives).
    pub prim_uvs: Vec<[Vec2; 3]>,
    /// Per element (derived, not stored): its diffuse albedo, the mean of
    /// its texture over its footprint (or its material's `kd`); empty when
    /// no object is textured.
    pub element_kd: Vec<Vec3>,
}

impl FieldTextures {
    /// The textures of `scene` on its `primitives` (as [`crate::field::primitive::primitives_of`] makes them).
    pub fn of_scene(scene: &Scene, primitives: &[Primitive]) -> Self {
        let st = &scene.textures;
        if st.is_empty() {
            return FieldTextures::default();
        }
        let meshes = primitives.iter().any(|p| {
            matches!(p.kind, PrimKind::Triangle { .. })
                && st.objects[p.object as usize].is_some_and(|o| o.uv == UvMap::Triangles)
        });
        let mut prim_uvs = Vec::new();
        if meshes {
            let mut first = vec![usize::MAX; scene.objects.len()];
            for (i, p) in primitives.iter().enumerate() {
                let o = p.object as usize;
                first[o] = first[o].min(i);
                prim_uvs.push(match &scene.objects[o].shape {
                    Shape::Mesh(mesh) if st.objects[o].is_some() => {
                        let t = (i - first[o]) % mesh.triangles.len();
                        crate::scene::texture::corner_uvs(&st.vertex_uvs[o], mesh.triangles[t])
                    }
                    _ => [Vec2::ZERO; 3],
                });
            }
        }
        FieldTextures {
            textures: st.textures.clone(),
            objects: st.objects.clone(),
            prim_uvs,
            element_kd: Vec::new(),
        }
    }

    /// Whether no object is textured.
    pub fn is_empty(&self) -> bool {
        self.objects.iter().all(|o| o.is_none())
    }

    /// The textured channels of object `object`, if any.
    #[inline]
    pub fn object(&self, object: u32) -> Option<&ObjectTextures> {
        self.objects.get(object as usize).and_then(|o| o.as_ref())
    }

    /// The uv of point `p` on primitive `prim` (id `id`) of an object with uv map `uv`.
    #[inline]
    pub fn uv_at(&self, uv: &UvMap, id: u32, prim: &Primitive, p: Vec3) -> Vec2 {
        if let Some(uv) = uv.analytic(p) {
            return uv;
        }
        match (prim.kind, self.prim_uvs.get(id as usize)) {
            (PrimKind::Triangle { corners, .. }, Some(uvs)) => triangle_uv(corners, *uvs, p),
            _ => Vec2::ZERO,
        }
    }

    /// `material` (primitive `id`'s) with its textured channels read at point `p`.
    #[inline]
    pub fn material_at(&self, material: Material, id: u32, prim: &Primitive, p: Vec3) -> Material {
        let Some(o) = self.object(prim.object) else {
            return material;
        };
        let uv = self.uv_at(&o.uv, id, prim, p);
        let (kd, ks) = o.read(&self.textures, (material.kd, material.ks), uv);
        Material { kd, ks, ..material }
    }

    /// Bytes held in memory (textures, uvs, element albedos).
    pub fn bytes(&self) -> u64 {
        self.textures.iter().map(Texture::bytes).sum::<u64>()
            + std::mem::size_of_val(self.objects.as_slice()) as u64
            + std::mem::size_of_val(self.prim_uvs.as_slice()) as u64
            + std::mem::size_of_val(self.element_kd.as_slice()) as u64
    }
}

/// The mean of `map` over the footprint of an element at `x` on a surface of
/// normal `n` in a subfield of axes `a`, `b` (direction `w`) and cell side
/// `h`: the cell `x + h (s a + t b)`, `s, t` in `[-1/2, 1/2]`, projected along
/// `w` onto the surface's tangent plane, read at `FOOTPRINT^2` points.
#[allow(clippy::too_many_arguments)]
pub fn footprint_mean(
    map: &TexMap,
    textures: &[Texture],
    uv_of: impl Fn(Vec3) -> Vec2,
    x: Vec3,
    n: Vec3,
    (a, b, w): (Vec3, Vec3, Vec3),
    h: f32,
) -> Vec3 {
    let nw = n.dot(w);
    let mut sum = Vec3::ZERO;
    for i in 0..FOOTPRINT {
        for j in 0..FOOTPRINT {
            let s = (i as f32 + 0.5) / FOOTPRINT as f32 - 0.5;
            let t = (j as f32 + 0.5) / FOOTPRINT as f32 - 0.5;
            let q = x + h * (s * a + t * b);
            let p = if nw.abs() > 1e-3 {
                q - w * (n.dot(q - x) / nw)
            } else {
                q
            };
            sum += map.value(textures, uv_of(p));
        }
    }
    sum / (FOOTPRINT * FOOTPRINT) as f32
}

/// Per element of `geo`, its diffuse albedo: the mean of its object's
/// diffuse texture over its footprint ([`footprint_mean`]), or its
/// material's `kd`.
pub fn element_albedos(geo: &FieldGeometry) -> Vec<Vec3> {
    let t = &geo.textures;
    let e = &geo.elements;
    (0..e.len())
        .into_par_iter()
        .map(|i| {
            let id = e.prim[i];
            let prim = &geo.primitives[id as usize];
            let material = &geo.materials[prim.object as usize];
            let Some((o, map)) = t.object(prim.object).and_then(|o| Some((o, o.kd?))) else {
                return material.kd;
            };
            let dir = geo.directions.get(e.subfield[i] as usize);
            let x = e.position[i];
            let n = prim.geometric_normal(x);
            let uv_of = |p: Vec3| t.uv_at(&o.uv, id, prim, p);
            footprint_mean(
                &map,
                &t.textures,
                uv_of,
                x,
                n,
                (dir.a, dir.b, dir.w),
                geo.grid.h,
            )
        })
        .collect()
}

impl FieldGeometry {
    /// Gives the geometry its textures and derives each element's albedo.
    pub fn attach_textures(&mut self, mut textures: FieldTextures) {
        textures.element_kd = Vec::new();
        let empty = textures.is_empty();
        self.textures = textures;
        if !empty {
            self.textures.element_kd = element_albedos(self);
        }
    }

    /// The diffuse albedo of element `e`: its footprint's mean where textured.
    #[inline]
    pub fn element_kd(&self, e: usize) -> Vec3 {
        match self.textures.element_kd.get(e) {
            Some(kd) => *kd,
            None => self.material_of(self.elements.prim[e]).kd,
        }
    }

    /// The material of primitive `prim` with its textures read at `p` (the eye's hit).
    #[inline]
    pub fn material_at(&self, prim: u32, p: Vec3) -> Material {
        let primitive = &self.primitives[prim as usize];
        let material = self.materials[primitive.object as usize];
        self.textures.material_at(material, prim, primitive, p)
    }
}
