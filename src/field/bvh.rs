//! A bounding volume hierarchy over every primitive of a [`Scene`] for ray casting.
//!
//! This module owns the acceleration structure over the scene's spheres,
//! parallelograms and mesh triangles (each met by [`crate::intersect`]): closest hit with the
//! surface normals a shader needs, and any-hit for shadow rays. It is built
//! deterministically (binned SAH, ties broken by order) and holds copies of
//! the geometry, so it does not borrow the scene. It knows nothing of
//! materials or light.

// `!(x > 0.0)` is meant: it also refuses NaN, which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::intersect::{self, Crossing};
use crate::scene::{Scene, Shape};
use glam::Vec3;

/// The closest intersection of a ray with the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit: `point = origin + t * dir`.
    pub t: f32,
    /// Index of the object in [`Scene::objects`].
    pub object: u32,
    /// Index of the triangle within its mesh; 0 for spheres and rectangles.
    pub primitive: u32,
    /// The hit point.
    pub point: Vec3,
    /// Unit front-facing normal of the object: outward for spheres,
    /// `edge_u x edge_v` for rectangles, by the winding for triangles.
    pub geometric_normal: Vec3,
    /// Unit shading normal: interpolated vertex normals where the mesh has
    /// them, flipped into the hemisphere of `geometric_normal`; otherwise
    /// equal to `geometric_normal`.
    pub shading_normal: Vec3,
}

/// One primitive in a form ready for intersection.
#[derive(Debug, Clone)]
enum Prim {
    Sphere {
        center: Vec3,
        radius: f32,
    },
    /// Parallelogram `origin + s*u + t*v`; also used for nothing else.
    Rect {
        origin: Vec3,
        u: Vec3,
        v: Vec3,
        normal: Vec3,
    },
    /// Triangle `a + s*e1 + t*e2`, with optional vertex normals.
    Tri {
        a: Vec3,
        e1: Vec3,
        e2: Vec3,
        normal: Vec3,
        vertex_normals: Option<[Vec3; 3]>,
    },
}

#[derive(Debug, Clone)]
struct PrimRef {
    prim: Prim,
    object: u32,
    primitive: u32,
}

/// A node: bounds and either two children (`count == 0`, left child is the
/// next node, right child at `offset`) or a leaf of `count` primitives
/// starting at `offset`.
#[derive(Debug, Clone, Copy)]
struct Node {
    lo: Vec3,
    hi: Vec3,
    offset: u32,
    count: u32,
}

/// Bounding volume hierarchy over all primitives of a scene.
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    prims: Vec<PrimRef>,
}

const MAX_LEAF: usize = 4;
const BINS: usize = 16;
/// Below this depth the build splits lists in half, so the tree is at most
/// `SAH_DEPTH + 32` deep and the traversal stack cannot overflow.
const SAH_DEPTH: usize = 64;
const STACK: usize = SAH_DEPTH + 40;

impl Bvh {
    /// Builds the hierarchy over every sphere, rectangle and mesh triangle of `scene`.
    pub fn build(scene: &Scene) -> Bvh {
        let mut prims = Vec::with_capacity(scene.primitive_count());
        for (o, object) in scene.objects.iter().enumerate() {
            let object_id = o as u32;
            match &object.shape {
                Shape::Sphere { center, radius } => prims.push(PrimRef {
                    prim: Prim::Sphere {
                        center: *center,
                        radius: *radius,
                    },
                    object: object_id,
                    primitive: 0,
                }),
                Shape::Rectangle {
                    origin,
                    edge_u,
                    edge_v,
                } => prims.push(PrimRef {
                    prim: Prim::Rect {
                        origin: *origin,
                        u: *edge_u,
                        v: *edge_v,
                        normal: edge_u.cross(*edge_v).normalize_or_zero(),
                    },
                    object: object_id,
                    primitive: 0,
                }),
                Shape::Mesh(mesh) => {
                    for (t, tri) in mesh.triangles.iter().enumerate() {
                        let [a, b, c] = mesh.corners(t);
                        let vertex_normals = mesh
                            .normals
                            .as_ref()
                            .map(|n| tri.map(|i| n.get(i as usize).copied().unwrap_or(Vec3::ZERO)));
                        prims.push(PrimRef {
                            prim: Prim::Tri {
                                a,
                                e1: b - a,
                                e2: c - a,
                                normal: (b - a).cross(c - a).normalize_or_zero(),
                                vertex_normals,
                            },
                            object: object_id,
                            primitive: t as u32,
                        });
                    }
                }
            }
        }
        Self::from_prims(prims)
    }

    /// Builds the hierarchy over a field's primitives, once per geometry (a
    /// two-sided object's second, flipped copies are left out): a hit's
    /// `object` is the primitive's object and its `primitive` the index of
    /// the primitive in `primitives`.
    pub fn from_primitives(primitives: &[crate::field::primitive::Primitive]) -> Bvh {
        use crate::field::primitive::PrimKind;
        let prims = primitives
            .iter()
            .enumerate()
            .filter(|(_, p)| !p.flipped)
            .map(|(index, p)| PrimRef {
                prim: match p.kind {
                    PrimKind::Sphere { center, radius } => Prim::Sphere { center, radius },
                    PrimKind::Quad {
                        origin,
                        edge_u,
                        edge_v,
                    } => Prim::Rect {
                        origin,
                        u: edge_u,
                        v: edge_v,
                        normal: edge_u.cross(edge_v).normalize_or_zero(),
                    },
                    PrimKind::Triangle {
                        corners: [a, b, c],
                        normals,
                    } => Prim::Tri {
                        a,
                        e1: b - a,
                        e2: c - a,
                        normal: (b - a).cross(c - a).normalize_or_zero(),
                        vertex_normals: Some(normals),
                    },
                },
                object: p.object,
                primitive: index as u32,
            })
            .collect();
        Self::from_prims(prims)
    }

    fn from_prims(prims: Vec<PrimRef>) -> Bvh {
        let bounds: Vec<(Vec3, Vec3)> = prims.iter().map(|p| p.prim.bounds()).collect();
        let centers: Vec<Vec3> = bounds.iter().map(|(lo, hi)| 0.5 * (*lo + *hi)).collect();
        let mut order: Vec<u32> = (0..prims.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * prims.len().max(1));
        if !prims.is_empty() {
            build_node(&mut nodes, &mut order, 0, 0, &bounds, &centers);
        }
        let mut slots: Vec<Option<PrimRef>> = prims.into_iter().map(Some).collect();
        let prims = order
            .iter()
            .map(|&i| {
                slots[i as usize]
                    .take()
                    .expect("each primitive appears once")
            })
            .collect();
        Bvh { nodes, prims }
    }

    /// Number of primitives held.
    pub fn primitive_count(&self) -> usize {
        self.prims.len()
    }

    /// The closest hit along `origin + t * dir` with `0 < t < t_max`, if any.
    ///
    /// `dir` need not be unit length; `t` is measured in units of `dir`.
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<Hit> {
        let mut best: Option<(f32, usize, f32, f32)> = None;
        let mut t_best = t_max;
        self.traverse(origin, dir, &mut t_best, |i, t, s, u| {
            best = Some((t, i, s, u));
            false
        });
        let (t, i, s, u) = best?;
        Some(self.prims[i].hit(origin, dir, t, s, u))
    }

    /// Whether anything lies along `origin + t * dir` with `0 < t < t_max`.
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_max: f32) -> bool {
        let mut found = false;
        let mut t_best = t_max;
        self.traverse(origin, dir, &mut t_best, |_, _, _, _| {
            found = true;
            true
        });
        found
    }

    /// Walks the tree front to back; `on_hit` returns whether to stop.
    fn traverse(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_best: &mut f32,
        mut on_hit: impl FnMut(usize, f32, f32, f32) -> bool,
    ) {
        if self.nodes.is_empty() || !(*t_best > 0.0) {
            return;
        }
        // Keep zero components finite so that flat boxes never give 0 * inf.
        let safe = |d: f32| {
            if d.abs() < 1e-30 {
                1e-30f32.copysign(d)
            } else {
                d
            }
        };
        let inv = Vec3::new(safe(dir.x), safe(dir.y), safe(dir.z)).recip();
        let neg = [inv.x < 0.0, inv.y < 0.0, inv.z < 0.0];
        let mut stack = [0u32; STACK];
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            let index = stack[top];
            if slab(node, origin, inv, *t_best).is_none() {
                continue;
            }
            if node.count > 0 {
                let start = node.offset as usize;
                for i in start..start + node.count as usize {
                    if let Some((t, s, u)) = self.prims[i].prim.intersect(origin, dir, *t_best) {
                        *t_best = t;
                        if on_hit(i, t, s, u) {
                            return;
                        }
                    }
                }
            } else {
                // Visit the child nearer along the split axis first.
                let (left, right) = (index + 1, node.offset);
                let axis = split_axis(&self.nodes[left as usize], &self.nodes[right as usize]);
                let (first, second) = if neg[axis] {
                    (right, left)
                } else {
                    (left, right)
                };
                stack[top] = second;
                stack[top + 1] = first;
                top += 2;
            }
        }
    }
}

/// The axis along which two sibling boxes are separated most.
fn split_axis(a: &Node, b: &Node) -> usize {
    let d = ((a.lo + a.hi) - (b.lo + b.hi)).abs();
    if d.x >= d.y && d.x >= d.z {
        0
    } else if d.y >= d.z {
        1
    } else {
        2
    }
}

/// Ray/box slab test; the entry distance if the ray meets the box before `t_max`.
#[inline]
fn slab(node: &Node, origin: Vec3, inv: Vec3, t_max: f32) -> Option<f32> {
    let t0 = (node.lo - origin) * inv;
    let t1 = (node.hi - origin) * inv;
    let near = t0.min(t1).max_element().max(0.0);
    let far = t0.max(t1).min_element().min(t_max);
    (near <= far * (1.0 + 4.0 * f32::EPSILON)).then_some(near)
}

fn surface_area(lo: Vec3, hi: Vec3) -> f32 {
    let d = (hi - lo).max(Vec3::ZERO);
    2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
}

/// Builds the subtree over `order` (global offset `base`); returns its node index.
fn build_node(
    nodes: &mut Vec<Node>,
    order: &mut [u32],
    base: usize,
    depth: usize,
    bounds: &[(Vec3, Vec3)],
    centers: &[Vec3],
) -> u32 {
    let index = nodes.len() as u32;
    let (lo, hi) = order.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &i| (lo.min(bounds[i as usize].0), hi.max(bounds[i as usize].1)),
    );
    nodes.push(Node {
        lo,
        hi,
        offset: base as u32,
        count: order.len() as u32,
    });
    if order.len() <= MAX_LEAF {
        return index;
    }
    let (clo, chi) = order.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &i| (lo.min(centers[i as usize]), hi.max(centers[i as usize])),
    );
    let extent = chi - clo;
    let bin_of = |axis: usize, c: Vec3| -> usize {
        let f = (c[axis] - clo[axis]) / extent[axis] * BINS as f32;
        (f as usize).min(BINS - 1)
    };

    // Binned SAH over the three axes; keep the cheapest split.
    let mut best: Option<(f32, usize, usize)> = None;
    for axis in 0..3 {
        if !(extent[axis] > 0.0) || depth >= SAH_DEPTH {
            continue;
        }
        let bins = BinnedAxis::of(order, bounds, |i| bin_of(axis, centers[i as usize]));
        if let Some((cost, split)) = bins.cheapest_split(order.len()) {
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, split));
            }
        }
    }

    let mid = match best {
        Some((cost, axis, split)) => {
            let leaf_cost = order.len() as f32 * surface_area(lo, hi);
            if order.len() <= 2 * MAX_LEAF && cost >= leaf_cost {
                return index;
            }
            partition(order, |i| bin_of(axis, centers[i as usize]) < split)
        }
        // All centres coincide, or the tree is deep: split the list in half.
        None => order.len() / 2,
    };
    let (left, right) = order.split_at_mut(mid);
    build_node(nodes, left, base, depth + 1, bounds, centers);
    let right_index = build_node(nodes, right, base + mid, depth + 1, bounds, centers);
    nodes[index as usize].count = 0;
    nodes[index as usize].offset = right_index;
    index
}

/// The primitives of a node binned along one axis by their centres: a
/// count and a bounding box per bin.
struct BinnedAxis {
    counts: [usize; BINS],
    boxes: [(Vec3, Vec3); BINS],
}

impl BinnedAxis {
    /// Bins the primitives of `order` by `bin_of`.
    fn of(order: &[u32], bounds: &[(Vec3, Vec3)], bin_of: impl Fn(u32) -> usize) -> Self {
        let mut counts = [0usize; BINS];
        let mut boxes = [(Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)); BINS];
        for &i in order {
            let b = bin_of(i);
            counts[b] += 1;
            boxes[b].0 = boxes[b].0.min(bounds[i as usize].0);
            boxes[b].1 = boxes[b].1.max(bounds[i as usize].1);
        }
        BinnedAxis { counts, boxes }
    }

    /// The surface-area cost of the cheapest split between bins and the
    /// first bin on its right (the first such split wins a tie); `None`
    /// where every split leaves a side empty (of `total` primitives).
    fn cheapest_split(&self, total: usize) -> Option<(f32, usize)> {
        // Sweep from the right to get the cost of every right part.
        let mut right_cost = [0.0f32; BINS];
        let (mut rlo, mut rhi, mut rn) = (
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
            0usize,
        );
        for b in (1..BINS).rev() {
            rlo = rlo.min(self.boxes[b].0);
            rhi = rhi.max(self.boxes[b].1);
            rn += self.counts[b];
            right_cost[b] = rn as f32 * surface_area(rlo, rhi);
        }
        let (mut llo, mut lhi, mut ln) = (
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
            0usize,
        );
        let mut best: Option<(f32, usize)> = None;
        for b in 0..BINS - 1 {
            llo = llo.min(self.boxes[b].0);
            lhi = lhi.max(self.boxes[b].1);
            ln += self.counts[b];
            if ln == 0 || ln == total {
                continue;
            }
            let cost = ln as f32 * surface_area(llo, lhi) + right_cost[b + 1];
            if best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, b + 1));
            }
        }
        best
    }
}

/// Stable partition: elements satisfying `pred` first; returns their count.
fn partition(order: &mut [u32], pred: impl Fn(u32) -> bool) -> usize {
    let (yes, no): (Vec<u32>, Vec<u32>) = order.iter().partition(|&&i| pred(i));
    let mid = yes.len();
    order[..mid].copy_from_slice(&yes);
    order[mid..].copy_from_slice(&no);
    mid
}

impl Prim {
    fn bounds(&self) -> (Vec3, Vec3) {
        match *self {
            Prim::Sphere { center, radius } => (center - radius, center + radius),
            Prim::Rect { origin, u, v, .. } => {
                let pts = [origin, origin + u, origin + v, origin + u + v];
                pts.iter()
                    .fold((pts[0], pts[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)))
            }
            Prim::Tri { a, e1, e2, .. } => {
                let (b, c) = (a + e1, a + e2);
                (a.min(b).min(c), a.max(b).max(c))
            }
        }
    }

    /// `(t, s, u)` of the nearest hit with `0 < t < t_max`; `(s, u)` are
    /// surface coordinates (barycentric for triangles, unused for spheres).
    #[inline]
    fn intersect(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<(f32, f32, f32)> {
        let crossing = match *self {
            Prim::Sphere { center, radius } => {
                let t = intersect::sphere(center, radius, origin, dir, 0.0, t_max)?;
                Crossing { t, s: 0.0, r: 0.0 }
            }
            Prim::Rect {
                origin: corner,
                u,
                v,
                ..
            } => intersect::parallelogram(corner, u, v, origin, dir, 0.0, t_max)?,
            Prim::Tri { a, e1, e2, .. } => intersect::triangle(a, e1, e2, origin, dir, 0.0, t_max)?,
        };
        Some((crossing.t, crossing.s, crossing.r))
    }
}

impl PrimRef {
    fn hit(&self, origin: Vec3, dir: Vec3, t: f32, s: f32, u: f32) -> Hit {
        let point = origin + dir * t;
        let (geometric_normal, shading_normal) = match self.prim {
            Prim::Sphere { center, .. } => {
                let n = (point - center).normalize_or_zero();
                (n, n)
            }
            Prim::Rect { normal, .. } => (normal, normal),
            Prim::Tri {
                normal,
                vertex_normals,
                ..
            } => {
                let shading = vertex_normals
                    .map(|[na, nb, nc]| (na * (1.0 - s - u) + nb * s + nc * u).normalize_or_zero())
                    .filter(|n| *n != Vec3::ZERO)
                    .map(|n| if n.dot(normal) < 0.0 { -n } else { n })
                    .unwrap_or(normal);
                (normal, shading)
            }
        };
        Hit {
            t,
            object: self.object,
            primitive: self.primitive,
            point,
            geometric_normal,
            shading_normal,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Mesh, Object};

    /// A tiny deterministic generator for test rays.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32) / (1u64 << 24) as f32
        }
        fn vec(&mut self, scale: f32) -> Vec3 {
            Vec3::new(self.next(), self.next(), self.next()) * 2.0 * scale - scale
        }
    }

    fn object(name: &str, shape: Shape) -> Object {
        Object {
            name: name.into(),
            shape,
            material: Material::default(),
            two_sided: false,
        }
    }

    fn test_scene(rng: &mut Lcg) -> Scene {
        let mut objects = Vec::new();
        for i in 0..20 {
            objects.push(object(
                &format!("s{i}"),
                Shape::Sphere {
                    center: rng.vec(2.0),
                    radius: 0.05 + 0.3 * rng.next(),
                },
            ));
        }
        for i in 0..10 {
            objects.push(object(
                &format!("r{i}"),
                Shape::Rectangle {
                    origin: rng.vec(2.0),
                    edge_u: rng.vec(0.8),
                    edge_v: rng.vec(0.8),
                },
            ));
        }
        // An axis-aligned rectangle: a flat bounding box.
        objects.push(object(
            "floor",
            Shape::Rectangle {
                origin: Vec3::new(-2.0, -2.0, -2.0),
                edge_u: Vec3::new(4.0, 0.0, 0.0),
                edge_v: Vec3::new(0.0, 0.0, 4.0),
            },
        ));
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for t in 0..300u32 {
            let a = rng.vec(2.0);
            positions.extend([a, a + rng.vec(0.3), a + rng.vec(0.3)]);
            triangles.push([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        let mut mesh = Mesh {
            positions,
            normals: None,
            triangles,
        };
        mesh.compute_smooth_normals();
        objects.push(object("mesh", Shape::Mesh(mesh)));
        Scene::new(objects, vec![]).expect("valid test scene")
    }

    fn brute_force(bvh: &Bvh, origin: Vec3, dir: Vec3, t_max: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut t_best = t_max;
        for p in &bvh.prims {
            if let Some((t, s, u)) = p.prim.intersect(origin, dir, t_best) {
                t_best = t;
                best = Some(p.hit(origin, dir, t, s, u));
            }
        }
        best
    }

    #[test]
    fn agrees_with_brute_force_on_random_rays() {
        let mut rng = Lcg(7);
        let scene = test_scene(&mut rng);
        let bvh = Bvh::build(&scene);
        assert_eq!(bvh.primitive_count(), scene.primitive_count());
        let mut hits = 0;
        for i in 0..20_000 {
            let origin = rng.vec(3.0);
            // Half the rays aim into the cluster of primitives, half go anywhere.
            let mut dir = if i % 2 == 0 {
                rng.vec(2.0) - origin
            } else {
                rng.vec(1.0)
            };
            if i % 7 == 0 {
                dir.y = 0.0; // some rays parallel to a plane of the floor's box
            }
            let t_max = if i % 3 == 0 {
                1.0 + rng.next() * 3.0
            } else {
                f32::INFINITY
            };
            let want = brute_force(&bvh, origin, dir, t_max);
            let got = bvh.intersect(origin, dir, t_max);
            match (want, got) {
                (None, None) => {}
                (Some(w), Some(g)) => {
                    hits += 1;
                    assert!(
                        (w.t - g.t).abs() <= 1e-5 * w.t.max(1.0),
                        "ray {i}: {w:?} vs {g:?}"
                    );
                    if w.t != g.t {
                        continue; // a tie between two primitives at the same distance
                    }
                    assert_eq!((w.object, w.primitive), (g.object, g.primitive), "ray {i}");
                    assert_eq!(w.geometric_normal, g.geometric_normal);
                }
                (w, g) => panic!("ray {i}: brute force {w:?}, bvh {g:?}"),
            }
            assert_eq!(bvh.occluded(origin, dir, t_max), got.is_some(), "ray {i}");
        }
        assert!(
            hits > 5_000,
            "only {hits} hits: the test rays miss too often"
        );
    }

    #[test]
    fn normals_follow_the_conventions() {
        let mut mesh = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            normals: Some(vec![Vec3::NEG_Z; 3]), // opposite to the winding
            triangles: vec![[0, 1, 2]],
        };
        let rect = Shape::Rectangle {
            origin: Vec3::new(0.0, 0.0, -1.0),
            edge_u: Vec3::Y,
            edge_v: Vec3::X,
        };
        mesh.positions.iter_mut().for_each(|p| p.z += 1.0);
        let scene = Scene::new(
            vec![
                object("tri", Shape::Mesh(mesh)),
                object("rect", rect),
                object(
                    "ball",
                    Shape::Sphere {
                        center: Vec3::new(5.0, 0.0, 0.0),
                        radius: 1.0,
                    },
                ),
            ],
            vec![],
        )
        .unwrap();
        let bvh = Bvh::build(&scene);
        let o = Vec3::new(0.2, 0.2, 3.0);
        let tri = bvh.intersect(o, Vec3::NEG_Z, f32::INFINITY).unwrap();
        assert_eq!((tri.object, tri.primitive), (0, 0));
        assert!((tri.t - 2.0).abs() < 1e-6);
        assert_eq!(tri.geometric_normal, Vec3::Z);
        assert_eq!(tri.shading_normal, Vec3::Z); // flipped to the winding's side
        let rect = bvh
            .intersect(Vec3::new(0.2, 0.2, 0.0), Vec3::NEG_Z, f32::INFINITY)
            .unwrap();
        assert_eq!(rect.object, 1);
        assert_eq!(rect.geometric_normal, Vec3::NEG_Z); // Y x X
        let ball = bvh
            .intersect(Vec3::new(5.0, 0.0, 3.0), Vec3::NEG_Z, f32::INFINITY)
            .unwrap();
        assert_eq!(ball.object, 2);
        assert!((ball.geometric_normal - Vec3::Z).length() < 1e-6);
        // From inside, the sphere's far side is hit and the normal still points out.
        let inside = bvh
            .intersect(Vec3::new(5.0, 0.0, 0.0), Vec3::X, f32::INFINITY)
            .unwrap();
        assert!(
            (inside.t - 1.0).abs() < 1e-6 && (inside.geometric_normal - Vec3::X).length() < 1e-6
        );
        assert!(bvh.intersect(o, Vec3::NEG_Z, 1.5).is_none());
        assert!(!bvh.occluded(o, Vec3::NEG_Z, 1.5));
    }
}
