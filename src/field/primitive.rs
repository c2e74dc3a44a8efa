//! Primitives: the scene flattened into spheres, quads and triangles that the
//! field rasterises, with their normals and exact ray intersections.
//!
//! A two-sided object contributes each primitive twice, the second copy
//! `flipped`, so that every primitive reflects and emits from its front only.

use crate::scene::{Material, Scene, Shape};
use glam::Vec3;

/// The geometry of one primitive in world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PrimKind {
    /// A sphere.
    Sphere {
        /// Centre.
        center: Vec3,
        /// Radius.
        radius: f32,
    },
    /// A parallelogram `origin + s*edge_u + t*edge_v`, s, t in [0, 1].
    Quad {
        /// Corner.
        origin: Vec3,
        /// First edge.
        edge_u: Vec3,
        /// Second edge.
        edge_v: Vec3,
    },
    /// A triangle with per-corner shading normals.
    Triangle {
        /// Corners.
        corners: [Vec3; 3],
        /// Shading normals at the corners (front-facing).
        normals: [Vec3; 3],
    },
}

/// One primitive with the object (and so the material) it belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// Index of the owning object in the scene.
    pub object: u32,
    /// Geometry.
    pub kind: PrimKind,
    /// Whether the front is the geometric back (the second copy of a two-sided object).
    pub flipped: bool,
}

/// No triangle across an edge: a mesh's boundary, a non-manifold edge, or
/// a primitive that is not a triangle.
pub const NO_NEIGHBOUR: u32 = u32::MAX;

/// A triangle as the eye's walk over its mesh reads it: its corners and
/// the triangles across its edges ([`neighbours_of`]), 48 bytes together
/// so that each step of a walk reads one cache line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshTriangle {
    /// Corners (zero for a primitive that is not a triangle).
    pub corners: [Vec3; 3],
    /// The triangles across edges `corner i - corner i+1`, or [`NO_NEIGHBOUR`].
    pub neighbours: [u32; 3],
}

impl MeshTriangle {
    /// Whether the triangle has no neighbour at all (or is no triangle).
    pub fn alone(&self) -> bool {
        self.neighbours == [NO_NEIGHBOUR; 3]
    }
}

/// Per primitive, its [`MeshTriangle`].
pub fn mesh_triangles_of(primitives: &[Primitive]) -> Vec<MeshTriangle> {
    primitives
        .iter()
        .zip(neighbours_of(primitives))
        .map(|(p, neighbours)| MeshTriangle {
            corners: match p.kind {
                PrimKind::Triangle { corners, .. } => corners,
                _ => [Vec3::ZERO; 3],
            },
            neighbours,
        })
        .collect()
}

/// Per primitive, the triangles of the same surface (object and side)
/// across its edges `corner i - corner i+1`, or [`NO_NEIGHBOUR`]. Corners
/// are matched by position, so a mesh whose vertices are split (per-face
/// normals or UVs) is still one surface; an edge shared by more than two
/// triangles links none of them.
pub fn neighbours_of(primitives: &[Primitive]) -> Vec<[u32; 3]> {
    use std::collections::HashMap;
    let mut neighbours = vec![[NO_NEIGHBOUR; 3]; primitives.len()];
    // Weld corners by position into vertex ids.
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let mut vertex = |p: Vec3| {
        let key = p.to_array().map(|x| (x + 0.0).to_bits()); // -0 == +0
        let next = ids.len() as u32;
        *ids.entry(key).or_insert(next)
    };
    // (surface, low vertex, high vertex, primitive * 3 + edge)
    let mut edges: Vec<(u32, u32, u32, u32)> = Vec::new();
    for (index, prim) in primitives.iter().enumerate() {
        if let PrimKind::Triangle { corners, .. } = prim.kind {
            let v = corners.map(&mut vertex);
            let surface = (prim.object << 1) | prim.flipped as u32;
            for e in 0..3 {
                let (a, b) = (v[e], v[(e + 1) % 3]);
                if a != b {
                    edges.push((surface, a.min(b), a.max(b), index as u32 * 3 + e as u32));
                }
            }
        }
    }
    edges.sort_unstable();
    for run in edges.chunk_by(|x, y| (x.0, x.1, x.2) == (y.0, y.1, y.2)) {
        if let [first, second] = run {
            let (p, q) = (first.3, second.3);
            neighbours[(p / 3) as usize][(p % 3) as usize] = q / 3;
            neighbours[(q / 3) as usize][(q % 3) as usize] = p / 3;
        }
    }
    neighbours
}

impl Primitive {
    /// Surface area.
    pub fn area(&self) -> f32 {
        match self.kind {
            PrimKind::Sphere { radius, .. } => 4.0 * std::f32::consts::PI * radius * radius,
            PrimKind::Quad { edge_u, edge_v, .. } => edge_u.cross(edge_v).length(),
            PrimKind::Triangle {
                corners: [a, b, c], ..
            } => 0.5 * (b - a).cross(c - a).length(),
        }
    }

    /// A point on the primitive from two uniform numbers in [0, 1),
    /// uniform by area.
    pub fn point_on(&self, u: f32, v: f32) -> Vec3 {
        match self.kind {
            PrimKind::Sphere { center, radius } => {
                let z = 1.0 - 2.0 * u;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let phi = std::f32::consts::TAU * v;
                center + radius * Vec3::new(r * phi.cos(), r * phi.sin(), z)
            }
            PrimKind::Quad {
                origin,
                edge_u,
                edge_v,
            } => origin + edge_u * u + edge_v * v,
            PrimKind::Triangle {
                corners: [a, b, c], ..
            } => {
                let su = u.sqrt();
                a * (1.0 - su) + b * (su * (1.0 - v)) + c * (su * v)
            }
        }
    }

    /// Geometric front normal at point `p` on the primitive.
    pub fn geometric_normal(&self, p: Vec3) -> Vec3 {
        let n = match self.kind {
            PrimKind::Sphere { center, .. } => (p - center).normalize_or_zero(),
            PrimKind::Quad { edge_u, edge_v, .. } => edge_u.cross(edge_v).normalize(),
            PrimKind::Triangle {
                corners: [a, b, c], ..
            } => (b - a).cross(c - a).normalize(),
        };
        if self.flipped {
            -n
        } else {
            n
        }
    }

    /// Shading normal at point `p` (interpolated vertex normals on meshes), on
    /// the same side as the geometric normal.
    pub fn shading_normal(&self, p: Vec3) -> Vec3 {
        let ng = self.geometric_normal(p);
        if let PrimKind::Triangle {
            corners: [a, b, c],
            normals,
        } = self.kind
        {
            let area = (b - a).cross(c - a);
            let inv = 1.0 / area.length_squared();
            let u = (c - b).cross(p - b).dot(area) * inv;
            let v = (a - c).cross(p - c).dot(area) * inv;
            let w = 1.0 - u - v;
            let mut n = (normals[0] * u + normals[1] * v + normals[2] * w).normalize_or_zero();
            if self.flipped {
                n = -n;
            }
            if n.dot(ng) <= 0.0 {
                return ng;
            }
            return n;
        }
        ng
    }

    /// The closest crossing `t` in `(t_min, t_max)` of the ray `origin + t dir`
    /// ([`crate::intersect`], edges included).
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
        use crate::intersect;
        match self.kind {
            PrimKind::Sphere { center, radius } => {
                intersect::sphere(center, radius, origin, dir, t_min, t_max)
            }
            PrimKind::Quad {
                origin: corner,
                edge_u,
                edge_v,
            } => intersect::parallelogram(corner, edge_u, edge_v, origin, dir, t_min, t_max)
                .map(|c| c.t),
            PrimKind::Triangle {
                corners: [a, b, c], ..
            } => intersect::triangle(a, b - a, c - a, origin, dir, t_min, t_max).map(|c| c.t),
        }
    }
}

/// Flattens a scene into primitives, object by object, in file order.
pub fn primitives_of(scene: &Scene) -> Vec<Primitive> {
    let mut out = Vec::new();
    for (index, object) in scene.objects.iter().enumerate() {
        let object_id = index as u32;
        let sides: &[bool] = if object.two_sided {
            &[false, true]
        } else {
            &[false]
        };
        for &flipped in sides {
            match &object.shape {
                Shape::Sphere { center, radius } => out.push(Primitive {
                    object: object_id,
                    kind: PrimKind::Sphere {
                        center: *center,
                        radius: *radius,
                    },
                    flipped,
                }),
                Shape::Rectangle {
                    origin,
                    edge_u,
                    edge_v,
                } => out.push(Primitive {
                    object: object_id,
                    kind: PrimKind::Quad {
                        origin: *origin,
                        edge_u: *edge_u,
                        edge_v: *edge_v,
                    },
                    flipped,
                }),
                Shape::Mesh(mesh) => {
                    for t in 0..mesh.triangles.len() {
                        let corners = mesh.corners(t);
                        let ng = (corners[1] - corners[0])
                            .cross(corners[2] - corners[0])
                            .normalize();
                        let normals = match &mesh.normals {
                            Some(ns) => mesh.triangles[t].map(|v| {
                                let n = ns[v as usize];
                                if n.dot(ng) > 0.0 {
                                    n
                                } else {
                                    ng
                                }
                            }),
                            None => [ng; 3],
                        };
                        out.push(Primitive {
                            object: object_id,
                            kind: PrimKind::Triangle { corners, normals },
                            flipped,
                        });
                    }
                }
            }
        }
    }
    out
}

/// The primitives whose material emits, in id order.
pub fn emitters_of(primitives: &[Primitive], materials: &[Material]) -> Vec<u32> {
    (0..primitives.len() as u32)
        .filter(|&p| materials[primitives[p as usize].object as usize].is_emitter())
        .collect()
}

/// Marks a primitive without a twin in [`twins_of`].
pub const NO_TWIN: u32 = u32::MAX;

/// Per primitive, the other side of the same surface: the flipped copy of a
/// two-sided object's primitive and back ([`NO_TWIN`] for one-sided ones).
/// [`primitives_of`] lays out a two-sided object's primitives as all its
/// front copies, then all its flipped copies in the same order.
pub fn twins_of(primitives: &[Primitive]) -> Vec<u32> {
    let mut twins = vec![NO_TWIN; primitives.len()];
    let mut start = 0;
    while start < primitives.len() {
        let object = primitives[start].object;
        let end = start
            + primitives[start..]
                .iter()
                .take_while(|p| p.object == object)
                .count();
        let half = (end - start) / 2;
        let paired = (end - start) % 2 == 0
            && (0..half).all(|i| {
                let (a, b) = (&primitives[start + i], &primitives[start + half + i]);
                !a.flipped && b.flipped && a.kind == b.kind
            });
        if paired && half > 0 {
            for i in 0..half {
                twins[start + i] = (start + half + i) as u32;
                twins[start + half + i] = (start + i) as u32;
            }
        }
        start = end;
    }
    twins
}

/// The materials of the scene's objects, indexed by object id.
pub fn materials_of(scene: &Scene) -> Vec<Material> {
    scene.objects.iter().map(|o| o.material).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quad_and_triangle_hits() {
        let quad = Primitive {
            object: 0,
            kind: PrimKind::Quad {
                origin: Vec3::new(-1.0, -1.0, 0.0),
                edge_u: Vec3::X * 2.0,
                edge_v: Vec3::Y * 2.0,
            },
            flipped: false,
        };
        assert_eq!(quad.intersect(Vec3::Z, -Vec3::Z, 0.0, 10.0), Some(1.0));
        assert_eq!(
            quad.intersect(Vec3::new(1.5, 0.0, 1.0), -Vec3::Z, 0.0, 10.0),
            None
        );
        assert_eq!(quad.geometric_normal(Vec3::ZERO), Vec3::Z);
        let tri = Primitive {
            object: 0,
            kind: PrimKind::Triangle {
                corners: [Vec3::ZERO, Vec3::X, Vec3::Y],
                normals: [Vec3::Z; 3],
            },
            flipped: true,
        };
        assert!(tri
            .intersect(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z, 0.0, 10.0)
            .is_some());
        assert!(tri
            .intersect(Vec3::new(0.8, 0.8, 1.0), -Vec3::Z, 0.0, 10.0)
            .is_none());
        assert_eq!(tri.geometric_normal(Vec3::ZERO), -Vec3::Z);
    }
}
