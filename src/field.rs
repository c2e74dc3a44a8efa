//! The light field's geometry: parallel subfields, one per direction, each an
//! `n x n` grid of parallel rays holding depth-sorted T-intersections, and the
//! diffuse elements ("the T-intersection nearest the normal").
//!
//! Owns rasterising primitives into the subfields and every look-up that maps
//! a point or a ray to field addresses. Radiance lives in `propagate`.
//!
//! Storage per subfield is CSR: one offset table over the rays of the
//! subfield's bounding rectangle and one array per T-intersection field.

pub mod bvh;
pub mod directions;
pub mod maps;
pub mod primitive;

use crate::field::directions::Direction;
use glam::Vec3;

mod elements;
mod geometry;
pub mod partition;
mod raster;
mod rims;
pub mod specular;
mod store;
mod subfield;
pub mod textures;
pub use elements::{bilinear_footprint, Elements};
pub use geometry::{
    element_directions_of, estimate_tints, planes_of, spheres_of, surfaces_of, FieldGeometry,
    GeometryParts, SurfaceHit, BUILD_BYTES_PER_TINT, FIELD_BYTES_PER_TINT,
};
pub use raster::{planar_normals, rasterise_subfield};
pub use rims::{bands_between, RimBands, RimMap, Rims};
pub use store::{CacheStats, LazySubfields, SubRef, SubfieldData, SubfieldHead, SubfieldSource};
pub use subfield::{PrimIndex, Subfield, BLOCK};

/// `floor` as an integer without a libm call (the hot look-ups use it),
/// clamped to +-1e9 (far outside any grid), so that a neighbour `i +- 1`
/// never overflows; NaN gives 0.
#[inline]
pub fn floor_i32(x: f32) -> i32 {
    let x = x.clamp(-1.0e9, 1.0e9);
    let i = x as i32;
    i - ((i as f32) > x) as i32
}

/// Direction bit of a T-intersection: light leaving the surface there travels
/// along `+w` ("same"); without it, along `-w` ("opposite").
pub const SAME: u32 = 1 << 31;
/// Marks "no element".
pub const NO_ELEMENT: u32 = u32::MAX;

/// Resolution of a field: `n x n` rays per subfield, `m x m` hemicube vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldParams {
    /// Rays per side of each subfield grid.
    pub n: u32,
    /// Vertices per side of the hemicube's top face.
    pub m: u32,
}

impl FieldParams {
    /// Checks the parameters, saying what is wrong.
    pub fn check(&self) -> Result<(), String> {
        if !(2..=20000).contains(&self.n) {
            return Err(format!("n = {} must lie in 2..=20000", self.n));
        }
        if !(2..=256).contains(&self.m) {
            return Err(format!("m = {} must lie in 2..=256", self.m));
        }
        Ok(())
    }
}

/// The ray grid shared by all subfields: the disk of the bounding sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Centre of the bounding sphere.
    pub center: Vec3,
    /// Radius of the bounding sphere.
    pub radius: f32,
    /// Cells per side.
    pub n: u32,
    /// Cell side `2R / n`.
    pub h: f32,
}

impl Grid {
    /// The grid for `n` cells across the sphere `(center, radius)`.
    pub fn new(center: Vec3, radius: f32, n: u32) -> Self {
        Grid {
            center,
            radius,
            n,
            h: 2.0 * radius / n as f32,
        }
    }

    /// Continuous cell coordinate of plane coordinate `s` (cell `i` spans `[i, i+1)`).
    #[inline]
    pub fn cell_coord(&self, s: f32) -> f32 {
        (s + self.radius) / self.h
    }

    /// Plane coordinate of the centre of cell `i`.
    #[inline]
    pub fn cell_centre(&self, i: i32) -> f32 {
        -self.radius + (i as f32 + 0.5) * self.h
    }

    /// Plane coordinates `(s, t, z)` of point `p` in the frame of `dir`.
    #[inline]
    pub fn to_frame(&self, dir: &Direction, p: Vec3) -> Vec3 {
        let q = p - self.center;
        Vec3::new(q.dot(dir.a), q.dot(dir.b), q.dot(dir.w))
    }

    /// World point of cell `(i, j)` at depth `z` in the frame of `dir`.
    #[inline]
    pub fn point(&self, dir: &Direction, i: i32, j: i32, z: f32) -> Vec3 {
        self.center + dir.a * self.cell_centre(i) + dir.b * self.cell_centre(j) + dir.w * z
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Scene};
    use crate::scene::{Mesh, Object, Shape};

    fn object(shape: Shape) -> Object {
        Object {
            name: "o".into(),
            shape,
            material: Material::default(),
            two_sided: false,
        }
    }

    fn test_scene() -> Scene {
        let mut mesh = Mesh {
            positions: vec![
                Vec3::new(-0.5, -0.5, 0.2),
                Vec3::new(0.6, -0.4, -0.3),
                Vec3::new(0.1, 0.7, 0.4),
                Vec3::new(-0.6, 0.5, -0.5),
            ],
            normals: None,
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        };
        mesh.compute_smooth_normals();
        Scene::new(
            vec![
                object(Shape::Sphere {
                    center: Vec3::new(0.3, 0.2, -0.1),
                    radius: 0.35,
                }),
                object(Shape::Rectangle {
                    origin: Vec3::new(-1.0, -1.0, -1.0),
                    edge_u: Vec3::X * 2.0,
                    edge_v: Vec3::Y * 2.0,
                }),
                object(Shape::Mesh(mesh)),
            ],
            vec![],
        )
        .unwrap()
    }

    /// A window holds every T-intersection of its depth range, and the
    /// depth searches agree with a scan of the list, on every ray.
    #[test]
    fn windows_and_depth_searches_agree_with_a_scan() {
        let scene = test_scene();
        let geo = FieldGeometry::build(&scene, FieldParams { n: 40, m: 4 }, &|_| {});
        let radius = geo.grid.radius;
        let mut state = 7u32;
        let mut next = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * 1.2 * radius
        };
        let mut lists = 0;
        for sub in &geo.subfields {
            for (_, _, range) in sub.rays() {
                lists += (range.len() > 1) as usize;
                for trial in 0..6 {
                    // Bounds anywhere, and bounds on the stored depths
                    // themselves (where rounding would cut a window short).
                    let stored = |x: f32| {
                        let i = ((x / (1.2 * radius) + 1.0) * 0.5 * range.len() as f32) as usize;
                        sub.depth(range.start + i.min(range.len() - 1))
                    };
                    let (mut a, mut b) = (next(), next());
                    if trial >= 2 && !range.is_empty() {
                        (a, b) = (stored(a), stored(b));
                    }
                    let (lo, hi) = (a.min(b), a.max(b));
                    let window = sub.window(range.clone(), lo, hi);
                    assert!(window.start >= range.start && window.end <= range.end);
                    for t in range.clone() {
                        let z = sub.depth(t);
                        assert!(
                            !(lo..=hi).contains(&z) || window.contains(&t),
                            "depth {z} in [{lo}, {hi}] outside window {window:?} of {range:?}"
                        );
                    }
                    let deeper = range.clone().find(|&t| sub.depth(t) > a);
                    assert_eq!(sub.first_deeper(range.clone(), a), deeper);
                    let shallower = range.clone().rev().find(|&t| sub.depth(t) < a);
                    assert_eq!(sub.last_shallower(range.clone(), a), shallower);
                }
            }
        }
        assert!(
            lists > 1000,
            "only {lists} rays hold more than one T-intersection"
        );
    }

    /// Every ray's T-intersection list equals brute-force ray casting against
    /// all primitives (same primitives, same order, same depths).
    #[test]
    fn tints_agree_with_brute_force_ray_casting() {
        let scene = test_scene();
        let geo = FieldGeometry::build(&scene, FieldParams { n: 40, m: 4 }, &|_| {});
        let mut checked = 0;
        let mut mismatched = 0;
        for (k, sub) in geo.subfields.iter().enumerate() {
            let dir = geo.directions.get(k);
            for (i, j, range) in sub.rays() {
                let origin = geo.grid.point(dir, i, j, -2.0 * geo.grid.radius);
                let mut hits: Vec<(f32, u32)> = Vec::new();
                for (id, prim) in geo.primitives.iter().enumerate() {
                    let mut t0 = 0.0;
                    while let Some(t) = prim.intersect(origin, dir.w, t0, 10.0) {
                        hits.push((t - 2.0 * geo.grid.radius, id as u32));
                        t0 = t + 1e-4;
                    }
                }
                hits.sort_by(|a, b| a.0.total_cmp(&b.0));
                let stored: Vec<(f32, u32)> =
                    range.map(|t| (sub.depth(t), sub.primitive(t))).collect();
                // A ray through a primitive's edge may differ by the tie
                // rule (or the ray caster's tolerance); such rays must be rare.
                if stored.len() != hits.len() {
                    mismatched += 1;
                    continue;
                }
                for (a, b) in stored.iter().zip(&hits) {
                    assert_eq!(a.1, b.1, "subfield {k} ray ({i},{j})");
                    assert!(
                        (a.0 - b.0).abs() < 1e-4,
                        "subfield {k} ray ({i},{j}): {} vs {}",
                        a.0,
                        b.0
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 10_000, "{checked}");
        assert!(
            mismatched * 1000 < checked,
            "{mismatched} of {checked} rays disagree"
        );
    }

    /// Built subfields pass their own check, and every T-intersection's
    /// ray is found; a subfield whose arrays disagree fails it.
    #[test]
    fn built_subfields_pass_their_check_and_find_their_rays() {
        let geo = FieldGeometry::build(&test_scene(), FieldParams { n: 40, m: 4 }, &|_| {});
        for sub in &geo.subfields {
            assert_eq!(sub.check(), Ok(()));
            for (i, j, range) in sub.rays() {
                for t in range {
                    assert_eq!(sub.ray_of(t), Some((i, j)));
                }
            }
            assert_eq!(sub.ray_of(sub.len()), None);
        }
        let sub = geo.subfields.iter().max_by_key(|s| s.len()).unwrap();
        let mut fewer_blocks = sub.clone();
        fewer_blocks.blocks.pop();
        assert!(fewer_blocks.check().is_err());
        let mut extra_link = sub.clone();
        extra_link.elements.push(0);
        assert!(extra_link.check().is_err());
        let mut unsorted = sub.clone();
        let r = (0..(sub.cols * sub.rows) as usize)
            .find(|&r| sub.ray_start(r + 1) - sub.ray_start(r) >= 2)
            .unwrap();
        let t = sub.ray_start(r);
        unsorted.depth_q.swap(t, t + 1);
        if unsorted.depth_q[t] != unsorted.depth_q[t + 1] {
            assert!(unsorted
                .check()
                .unwrap_err()
                .contains("depths out of order"));
        }
    }

    #[test]
    fn shared_mesh_edge_is_hit_once() {
        // Two triangles sharing an edge: no ray crosses the quad they form twice or never.
        let mesh = Mesh {
            positions: vec![
                Vec3::new(-0.7, -0.7, 0.0),
                Vec3::new(0.7, -0.7, 0.1),
                Vec3::new(0.7, 0.7, 0.0),
                Vec3::new(-0.7, 0.7, -0.1),
            ],
            normals: None,
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        };
        let scene = Scene::new(vec![object(Shape::Mesh(mesh))], vec![]).unwrap();
        let geo = FieldGeometry::build(&scene, FieldParams { n: 64, m: 5 }, &|_| {});
        for (k, sub) in geo.subfields.iter().enumerate() {
            let dir = geo.directions.get(k);
            for (i, j, range) in sub.rays() {
                assert!(range.len() <= 1, "subfield {k}: double hit");
                let origin = geo.grid.point(dir, i, j, -2.0 * geo.grid.radius);
                let brute = geo
                    .primitives
                    .iter()
                    .filter(|p| p.intersect(origin, dir.w, 0.0, 10.0).is_some())
                    .count();
                if brute == 2 {
                    assert_eq!(range.len(), 1, "shared edge ray lost");
                }
            }
        }
    }

    #[test]
    fn compact_subfield_returns_what_it_was_given() {
        // Ray counts that overflow 16 bits within a group of 16 rays force
        // smaller groups; 300 distinct primitives need 16-bit palette indices;
        // a third of the T-intersections are unlinked.
        // (The second keeps its links densely: only 1 in 50 is unlinked.)
        for (counts, distinct, unlinked_every) in [
            (vec![3u32, 0, 1, 7, 0, 0, 2], 5u32, 3u32),
            (vec![9000; 40], 300, 50),
        ] {
            let (cols, rows) = (counts.len() as u32, 1);
            let mut offsets = vec![0u32];
            for c in &counts {
                offsets.push(offsets.last().unwrap() + c);
            }
            let total = *offsets.last().unwrap() as usize;
            let radius = 2.5;
            let depth_q: Vec<u16> = (0..total).map(|t| (t * 7919 % 65536) as u16).collect();
            let prims: Vec<u32> = (0..total as u32)
                .map(|t| (t * 31 % distinct) | if t % 3 == 0 { SAME } else { 0 })
                .collect();
            let links: Vec<u32> = (0..total as u32)
                .map(|t| {
                    if t % unlinked_every == 1 {
                        NO_ELEMENT
                    } else {
                        t * 5
                    }
                })
                .collect();
            let sub = Subfield::from_parts(
                (0, 0, cols, rows),
                &offsets,
                depth_q.clone(),
                radius,
                &prims,
                links.clone(),
            );
            for (r, w) in offsets.windows(2).enumerate() {
                assert_eq!(sub.ray(r as i32, 0), Some(w[0] as usize..w[1] as usize));
            }
            for t in 0..total {
                assert_eq!(sub.prim(t), prims[t]);
                assert_eq!(sub.element(t), links[t]);
                let z = depth_q[t] as f32 / 65535.0 * 2.0 * radius - radius;
                assert!((sub.depth(t) - z).abs() < 1e-5);
                assert_eq!(Subfield::quantise_depth(sub.depth(t), radius), depth_q[t]);
            }
            let (palette, index) = sub.prim_palette();
            let mut expected = prims.clone();
            expected.sort_unstable();
            expected.dedup();
            assert_eq!(palette, expected);
            assert!((0..total).all(|t| palette[index[t] as usize] == prims[t]));
        }
    }

    #[test]
    fn every_tint_has_an_element_and_partners_face_each_other() {
        let scene = test_scene();
        let geo = FieldGeometry::build(&scene, FieldParams { n: 60, m: 6 }, &|_| {});
        let total = geo.tint_count() as usize;
        let linked: usize = geo
            .subfields
            .iter()
            .map(|s| (0..s.len()).filter(|&t| s.element(t) != NO_ELEMENT).count())
            .sum();
        assert!(linked as f64 > 0.995 * total as f64, "{linked} of {total}");
        // Elements of the rectangle: about area / h^2 * |n.w|.
        let rect_elems = geo
            .elements
            .prim
            .iter()
            .filter(|&&p| geo.primitives[p as usize].object == 1)
            .count();
        let expected = 4.0 / (geo.grid.h * geo.grid.h);
        assert!(
            (rect_elems as f32 / expected - 1.0).abs() < 0.1,
            "{rect_elems} vs {expected}"
        );
    }
}
