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

mod build;
mod packet;

use crate::intersect::{self, Crossing};
use crate::scene::{Scene, Shape};
use build::build_node;
use glam::Vec3;
pub use packet::PACKET;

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

/// What a hit reports of the primitive it meets.
#[derive(Debug, Clone, Copy)]
struct PrimRef {
    object: u32,
    primitive: u32,
}

/// A primitive on its way into the hierarchy: how it is met, what it is,
/// and a triangle's vertex normals.
struct Entry {
    test: Compact,
    id: PrimRef,
    normals: Option<[Vec3; 3]>,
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
    /// Per primitive (in the leaves' order), what the traversal tests: 40
    /// bytes, so that a leaf's primitives share few cache lines.
    tests: Vec<Compact>,
    /// Per primitive, what a hit reports.
    refs: Vec<PrimRef>,
    /// Per primitive, a triangle's vertex normals (zero where it has none);
    /// empty where no primitive has them.
    normals: Vec<[Vec3; 3]>,
}

/// A primitive as the traversal meets it: a triangle `a + s e1 + r e2`, a
/// parallelogram of the same form, or a sphere of centre `a` and radius
/// `e1.x`.
#[derive(Debug, Clone, Copy)]
struct Compact {
    a: Vec3,
    e1: Vec3,
    e2: Vec3,
    kind: CompactKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CompactKind {
    Sphere,
    Rect,
    Tri,
}

impl Compact {
    fn sphere(center: Vec3, radius: f32) -> Compact {
        Compact {
            a: center,
            e1: Vec3::new(radius, 0.0, 0.0),
            e2: Vec3::ZERO,
            kind: CompactKind::Sphere,
        }
    }

    fn flat(a: Vec3, e1: Vec3, e2: Vec3, kind: CompactKind) -> Compact {
        Compact { a, e1, e2, kind }
    }

    fn bounds(&self) -> (Vec3, Vec3) {
        let (a, e1, e2) = (self.a, self.e1, self.e2);
        match self.kind {
            CompactKind::Sphere => (a - e1.x, a + e1.x),
            CompactKind::Rect => {
                let pts = [a, a + e1, a + e2, a + e1 + e2];
                pts.iter()
                    .fold((pts[0], pts[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)))
            }
            CompactKind::Tri => {
                let (b, c) = (a + e1, a + e2);
                (a.min(b).min(c), a.max(b).max(c))
            }
        }
    }

    /// `(t, s, u)` of the nearest crossing with `t_min < t < t_max`; `(s,
    /// u)` are surface coordinates (barycentric for triangles, unused for
    /// spheres).
    #[inline]
    fn intersect(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Crossing> {
        match self.kind {
            CompactKind::Tri => {
                intersect::triangle(self.a, self.e1, self.e2, origin, dir, t_min, t_max)
            }
            CompactKind::Rect => {
                intersect::parallelogram(self.a, self.e1, self.e2, origin, dir, t_min, t_max)
            }
            CompactKind::Sphere => {
                let t = intersect::sphere(self.a, self.e1.x, origin, dir, t_min, t_max)?;
                Some(Crossing { t, s: 0.0, r: 0.0 })
            }
        }
    }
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
        let mut entries = Vec::with_capacity(scene.primitive_count());
        for (o, object) in scene.objects.iter().enumerate() {
            let id = |primitive: u32| PrimRef {
                object: o as u32,
                primitive,
            };
            match &object.shape {
                Shape::Sphere { center, radius } => entries.push(Entry {
                    test: Compact::sphere(*center, *radius),
                    id: id(0),
                    normals: None,
                }),
                Shape::Rectangle {
                    origin,
                    edge_u,
                    edge_v,
                } => entries.push(Entry {
                    test: Compact::flat(*origin, *edge_u, *edge_v, CompactKind::Rect),
                    id: id(0),
                    normals: None,
                }),
                Shape::Mesh(mesh) => {
                    for (t, tri) in mesh.triangles.iter().enumerate() {
                        let [a, b, c] = mesh.corners(t);
                        entries.push(Entry {
                            test: Compact::flat(a, b - a, c - a, CompactKind::Tri),
                            id: id(t as u32),
                            normals: mesh.normals.as_ref().map(|n| {
                                tri.map(|i| n.get(i as usize).copied().unwrap_or(Vec3::ZERO))
                            }),
                        });
                    }
                }
            }
        }
        Self::from_entries(entries)
    }

    /// Builds the hierarchy over a field's primitives, once per geometry (a
    /// two-sided object's second, flipped copies are left out): a hit's
    /// `object` is the primitive's object and its `primitive` the index of
    /// the primitive in `primitives`.
    pub fn from_primitives(primitives: &[crate::field::primitive::Primitive]) -> Bvh {
        Self::of_primitives(primitives, true)
    }

    /// [`Self::from_primitives`] without the triangles' vertex normals (a
    /// hit's shading normal is its geometric one): what the eye's exact
    /// visibility casts through, 48 bytes a primitive besides the nodes.
    pub fn visibility_of(primitives: &[crate::field::primitive::Primitive]) -> Bvh {
        Self::of_primitives(primitives, false)
    }

    fn of_primitives(primitives: &[crate::field::primitive::Primitive], normals: bool) -> Bvh {
        use crate::field::primitive::PrimKind;
        let entries = primitives
            .iter()
            .enumerate()
            .filter(|(_, p)| !p.flipped)
            .map(|(index, p)| {
                let (test, vertex_normals) = match p.kind {
                    PrimKind::Sphere { center, radius } => (Compact::sphere(center, radius), None),
                    PrimKind::Quad {
                        origin,
                        edge_u,
                        edge_v,
                    } => (
                        Compact::flat(origin, edge_u, edge_v, CompactKind::Rect),
                        None,
                    ),
                    PrimKind::Triangle {
                        corners: [a, b, c],
                        normals: n,
                    } => (
                        Compact::flat(a, b - a, c - a, CompactKind::Tri),
                        normals.then_some(n),
                    ),
                };
                Entry {
                    test,
                    id: PrimRef {
                        object: p.object,
                        primitive: index as u32,
                    },
                    normals: vertex_normals,
                }
            })
            .collect();
        Self::from_entries(entries)
    }

    fn from_entries(entries: Vec<Entry>) -> Bvh {
        let bounds: Vec<(Vec3, Vec3)> = entries.iter().map(|e| e.test.bounds()).collect();
        let centers: Vec<Vec3> = bounds.iter().map(|(lo, hi)| 0.5 * (*lo + *hi)).collect();
        let mut order: Vec<u32> = (0..entries.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * entries.len().max(1));
        if !entries.is_empty() {
            build_node(&mut nodes, &mut order, 0, 0, &bounds, &centers);
        }
        nodes.shrink_to_fit();
        let in_order = || order.iter().map(|&i| &entries[i as usize]);
        let normals = if entries.iter().any(|e| e.normals.is_some()) {
            in_order()
                .map(|e| e.normals.unwrap_or([Vec3::ZERO; 3]))
                .collect()
        } else {
            Vec::new()
        };
        Bvh {
            nodes,
            tests: in_order().map(|e| e.test).collect(),
            refs: in_order().map(|e| e.id).collect(),
            normals,
        }
    }

    /// Number of primitives held.
    pub fn primitive_count(&self) -> usize {
        self.refs.len()
    }

    /// The closest hit along `origin + t * dir` with `0 < t < t_max`, if any.
    ///
    /// `dir` need not be unit length; `t` is measured in units of `dir`.
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<Hit> {
        let mut best: Option<(f32, usize, f32, f32)> = None;
        let mut t_best = t_max;
        self.traverse(
            origin,
            dir,
            (0.0, &mut t_best),
            |_, _| true,
            |i, t, s, u| {
                best = Some((t, i, s, u));
                false
            },
        );
        let (t, i, s, u) = best?;
        Some(self.hit(i, origin, dir, (t, s, u)))
    }

    /// The nearest crossing along `origin + t * dir` with `t_min < t <
    /// t_max` whose primitive and `t` `accept` takes: the primitive's index
    /// (as a [`Hit`]'s `primitive`) and `t`, without the normals. What the
    /// eye's exact visibility asks of a hierarchy over a field's primitives.
    pub fn nearest_accepted(
        &self,
        origin: Vec3,
        dir: Vec3,
        (t_min, t_max): (f32, f32),
        mut accept: impl FnMut(u32, f32) -> bool,
    ) -> Option<(u32, f32)> {
        let mut best = None;
        let mut t_best = t_max;
        self.traverse(
            origin,
            dir,
            (t_min, &mut t_best),
            |i, t| accept(self.refs[i].primitive, t),
            |i, t, _, _| {
                best = Some((self.refs[i].primitive, t));
                false
            },
        );
        best
    }

    /// Bytes the hierarchy holds.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node>()
            + self.tests.capacity() * std::mem::size_of::<Compact>()
            + self.refs.capacity() * std::mem::size_of::<PrimRef>()
            + self.normals.capacity() * std::mem::size_of::<[Vec3; 3]>()
    }

    /// Whether anything lies along `origin + t * dir` with `0 < t < t_max`.
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_max: f32) -> bool {
        let mut found = false;
        let mut t_best = t_max;
        self.traverse(
            origin,
            dir,
            (0.0, &mut t_best),
            |_, _| true,
            |_, _, _, _| {
                found = true;
                true
            },
        );
        found
    }

    /// Walks the tree front to back over crossings with `t_min < t <
    /// t_best`: a crossing counts where `accept` takes it (it then bounds
    /// `t_best`), and `on_hit` returns whether to stop. Both children of a
    /// node are tested against the ray there, the nearer visited first and
    /// the farther kept with its entry distance, skipped when popped if a
    /// nearer hit has been found since.
    fn traverse(
        &self,
        origin: Vec3,
        dir: Vec3,
        (t_min, t_best): (f32, &mut f32),
        accept: impl FnMut(usize, f32) -> bool,
        on_hit: impl FnMut(usize, f32, f32, f32) -> bool,
    ) {
        self.traverse_from(0, origin, dir, (t_min, t_best), accept, on_hit);
    }

    /// [`Self::traverse`] over the subtree of node `root`.
    #[inline]
    fn traverse_from(
        &self,
        root: u32,
        origin: Vec3,
        dir: Vec3,
        (t_min, t_best): (f32, &mut f32),
        mut accept: impl FnMut(usize, f32) -> bool,
        mut on_hit: impl FnMut(usize, f32, f32, f32) -> bool,
    ) {
        if self.nodes.is_empty() || !(*t_best > t_min) {
            return;
        }
        let inv = safe_inverse(dir);
        if slab(&self.nodes[root as usize], origin, inv, *t_best).is_none() {
            return;
        }
        let mut stack = [(0u32, 0f32); STACK];
        let mut top = 0usize;
        let mut index = root;
        loop {
            let node = &self.nodes[index as usize];
            if node.count > 0 {
                let start = node.offset as usize;
                for i in start..start + node.count as usize {
                    let Some(c) = self.tests[i].intersect(origin, dir, t_min, *t_best) else {
                        continue;
                    };
                    if !accept(i, c.t) {
                        continue;
                    }
                    *t_best = c.t;
                    if on_hit(i, c.t, c.s, c.r) {
                        return;
                    }
                }
            } else {
                let (left, right) = (index + 1, node.offset);
                let near_left = slab(&self.nodes[left as usize], origin, inv, *t_best);
                let near_right = slab(&self.nodes[right as usize], origin, inv, *t_best);
                match (near_left, near_right) {
                    (Some(l), Some(r)) => {
                        let (first, second, entry) = if r < l {
                            (right, left, l)
                        } else {
                            (left, right, r)
                        };
                        stack[top] = (second, entry);
                        top += 1;
                        index = first;
                        continue;
                    }
                    (Some(_), None) => {
                        index = left;
                        continue;
                    }
                    (None, Some(_)) => {
                        index = right;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            match pop_entered(&stack, &mut top, *t_best) {
                Some(next) => index = next,
                None => return,
            }
        }
    }
}

/// `1 / dir` with zero components kept finite, so that flat boxes never
/// give `0 * inf`.
#[inline]
fn safe_inverse(dir: Vec3) -> Vec3 {
    let safe = |d: f32| {
        if d.abs() < 1e-30 {
            1e-30f32.copysign(d)
        } else {
            d
        }
    };
    Vec3::new(safe(dir.x), safe(dir.y), safe(dir.z)).recip()
}

/// The node last kept on `stack` (below `top`) that the ray enters before
/// `t_best`, dropping those it enters beyond; `None` when none is left.
#[inline]
fn pop_entered(stack: &[(u32, f32)], top: &mut usize, t_best: f32) -> Option<u32> {
    while *top > 0 {
        *top -= 1;
        let (next, entry) = stack[*top];
        if entry <= t_best {
            return Some(next);
        }
    }
    None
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

impl Bvh {
    /// The hit on primitive `i` (in the leaves' order) at `(t, s, u)`.
    fn hit(&self, i: usize, origin: Vec3, dir: Vec3, (t, s, u): (f32, f32, f32)) -> Hit {
        let test = &self.tests[i];
        let point = origin + dir * t;
        let (geometric_normal, shading_normal) = match test.kind {
            CompactKind::Sphere => {
                let n = (point - test.a).normalize_or_zero();
                (n, n)
            }
            CompactKind::Rect => {
                let n = test.e1.cross(test.e2).normalize_or_zero();
                (n, n)
            }
            CompactKind::Tri => {
                let normal = test.e1.cross(test.e2).normalize_or_zero();
                let shading = self
                    .normals
                    .get(i)
                    .map(|[na, nb, nc]| {
                        (*na * (1.0 - s - u) + *nb * s + *nc * u).normalize_or_zero()
                    })
                    .filter(|n| *n != Vec3::ZERO)
                    .map(|n| if n.dot(normal) < 0.0 { -n } else { n })
                    .unwrap_or(normal);
                (normal, shading)
            }
        };
        let PrimRef { object, primitive } = self.refs[i];
        Hit {
            t,
            object,
            primitive,
            point,
            geometric_normal,
            shading_normal,
        }
    }
}

#[cfg(test)]
mod tests;
