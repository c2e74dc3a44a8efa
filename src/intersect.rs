//! Ray-primitive intersection: the one routine for spheres, parallelograms
//! and triangles that the field's primitives, the eye's march, the BVH and
//! emitter sampling all call.
//!
//! Each takes a ray `origin + t dir` (`dir` of any length, `t` in units of
//! it) and an open interval `(t_min, t_max)`, and answers the nearest
//! crossing inside it with the surface coordinates a shader needs. The
//! tests are exact (no widening tolerance: a ray through a shared edge of
//! two triangles meets one of them); a ray parallel to a plane, or a
//! degenerate primitive, meets nothing, and so does a NaN anywhere
//! (`!(x > 0.0)` is meant: it refuses NaN, which `x <= 0.0` would let through).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

/// Where a ray meets a primitive: `t` along it and the surface coordinates
/// (a parallelogram's `(s, r)` along its edges; a triangle's barycentric
/// weights of its second and third corners; zero on a sphere).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Ray parameter of the crossing.
    pub t: f32,
    /// First surface coordinate.
    pub s: f32,
    /// Second surface coordinate.
    pub r: f32,
}

/// Both crossings `t0 <= t1` of the line `origin + t dir` with the sphere
/// `(center, radius)`, or `None` where it passes outside. The discriminant
/// comes from the perpendicular distance and the roots from the stable
/// quadratic formula, so that a far or grazing ray keeps its digits.
#[inline]
pub fn sphere_roots(center: Vec3, radius: f32, origin: Vec3, dir: Vec3) -> Option<(f32, f32)> {
    let oc = origin - center;
    let a = dir.length_squared();
    let b = oc.dot(dir);
    let perp = oc - dir * (b / a);
    let disc = radius * radius - perp.length_squared();
    if !(disc >= 0.0) {
        return None;
    }
    let q = -(b + b.signum() * (a * disc).sqrt());
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    let c = oc.length_squared() - radius * radius;
    let (t0, t1) = (c / q, q / a);
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// The first crossing in `(t_min, t_max)` of the ray with the sphere
/// `(center, radius)`.
#[inline]
pub fn sphere(
    center: Vec3,
    radius: f32,
    origin: Vec3,
    dir: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<f32> {
    let (t0, t1) = sphere_roots(center, radius, origin, dir)?;
    [t0, t1].into_iter().find(|&t| t > t_min && t < t_max)
}

/// The crossing in `(t_min, t_max)` of the ray with the parallelogram
/// `corner + s edge_u + r edge_v`, `s, r` in `[0, 1]`.
#[inline]
pub fn parallelogram(
    corner: Vec3,
    edge_u: Vec3,
    edge_v: Vec3,
    origin: Vec3,
    dir: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<Crossing> {
    // Moller-Trumbore, as for a triangle, with the parallelogram's bounds
    // on the coordinates.
    let m = moller_trumbore(corner, edge_u, edge_v, origin, dir);
    m.within(t_min, t_max, false).then_some(Crossing {
        t: m.t,
        s: m.s,
        r: m.r,
    })
}

/// The crossing in `(t_min, t_max)` of the ray with the triangle
/// `a, a + e1, a + e2` (Moller-Trumbore; the coordinates are the weights of
/// the second and third corners).
#[inline]
pub fn triangle(
    a: Vec3,
    e1: Vec3,
    e2: Vec3,
    origin: Vec3,
    dir: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<Crossing> {
    let m = moller_trumbore(a, e1, e2, origin, dir);
    m.within(t_min, t_max, true).then_some(Crossing {
        t: m.t,
        s: m.s,
        r: m.r,
    })
}

/// Where a ray `origin + t dir` meets the plane of `a + s e1 + r e2`
/// (Moller-Trumbore, without a branch, so that a packet's rays are met
/// lane by lane in vector registers): `det` is zero or not finite where
/// the ray is parallel to the plane or the edges degenerate.
#[derive(Debug, Clone, Copy)]
pub struct PlaneCrossing {
    /// The determinant of `[-dir, e1, e2]`.
    pub det: f32,
    /// The coordinate along `e1`.
    pub s: f32,
    /// The coordinate along `e2`.
    pub r: f32,
    /// The ray parameter.
    pub t: f32,
}

impl PlaneCrossing {
    /// Whether the crossing lies in `(t_min, t_max)` and within the
    /// triangle `a, a + e1, a + e2` (`triangle`) or the parallelogram
    /// `s, r` in `[0, 1]`.
    #[inline(always)]
    pub fn within(&self, t_min: f32, t_max: f32, triangle: bool) -> bool {
        let far_edge = if triangle { self.s + self.r } else { self.r };
        self.det != 0.0
            && self.det.is_finite()
            && self.s >= 0.0
            && self.s <= 1.0
            && self.r >= 0.0
            && far_edge <= 1.0
            && self.t > t_min
            && self.t < t_max
    }
}

/// The [`PlaneCrossing`] of ray `origin + t dir` with `a + s e1 + r e2`.
#[inline(always)]
pub fn moller_trumbore(a: Vec3, e1: Vec3, e2: Vec3, origin: Vec3, dir: Vec3) -> PlaneCrossing {
    let p = dir.cross(e2);
    let det = e1.dot(p);
    let inv = 1.0 / det;
    let to_origin = origin - a;
    let q = to_origin.cross(e1);
    PlaneCrossing {
        det,
        s: to_origin.dot(p) * inv,
        r: dir.dot(q) * inv,
        t: e2.dot(q) * inv,
    }
}

/// Whether point `p` in the plane of triangle `[a, b, c]` lies inside it or
/// within `margin` (a distance) of its edges.
#[inline]
pub fn triangle_holds(a: Vec3, b: Vec3, c: Vec3, p: Vec3, margin: f32) -> bool {
    let nn = (b - a).cross(c - a);
    let reach = margin * nn.length();
    let outside = |u: Vec3, v: Vec3| (v - u).cross(p - u).dot(nn) < -reach * (v - u).length();
    !(outside(a, b) || outside(b, c) || outside(c, a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_from_outside_inside_and_behind() {
        let c = Vec3::new(0.0, 0.0, 5.0);
        let t = |o: Vec3, d: Vec3| sphere(c, 1.0, o, d, 0.0, f32::INFINITY);
        assert_eq!(t(Vec3::ZERO, Vec3::Z), Some(4.0));
        // The length of `dir` scales t.
        assert_eq!(t(Vec3::ZERO, 2.0 * Vec3::Z), Some(2.0));
        // From inside: the far side.
        assert_eq!(t(c, Vec3::Z), Some(1.0));
        // Behind, and beside.
        assert_eq!(t(Vec3::ZERO, -Vec3::Z), None);
        assert_eq!(t(Vec3::new(1.01, 0.0, 0.0), Vec3::Z), None);
        // The interval is open at both ends.
        assert_eq!(sphere(c, 1.0, Vec3::ZERO, Vec3::Z, 4.0, 10.0), Some(6.0));
        assert_eq!(sphere(c, 1.0, Vec3::ZERO, Vec3::Z, 0.0, 4.0), None);
    }

    #[test]
    fn a_far_grazing_ray_keeps_its_digits() {
        // 1e4 radii away, passing 0.6 radii from the centre: the near root
        // is 1e4 - 0.8 to f32's precision (the naive b^2 - c form loses
        // about a third of the digits here).
        let (t0, t1) = sphere_roots(Vec3::new(0.0, 0.6, 1e4), 1.0, Vec3::ZERO, Vec3::Z).unwrap();
        assert!((t0 - (1e4 - 0.8)).abs() <= 1e-3, "{t0}");
        assert!((t1 - (1e4 + 0.8)).abs() <= 1e-3, "{t1}");
    }

    #[test]
    fn parallelogram_coordinates_along_skew_edges() {
        let (corner, u, v) = (Vec3::ZERO, Vec3::X * 2.0, Vec3::new(1.0, 1.0, 0.0));
        let hit =
            parallelogram(corner, u, v, Vec3::new(1.5, 0.5, 1.0), -Vec3::Z, 0.0, 9.0).unwrap();
        assert_eq!(hit.t, 1.0);
        assert!(
            (hit.s - 0.5).abs() < 1e-6 && (hit.r - 0.5).abs() < 1e-6,
            "{hit:?}"
        );
        // Outside the skew edge, inside the bounding box.
        assert!(
            parallelogram(corner, u, v, Vec3::new(0.2, 0.9, 1.0), -Vec3::Z, 0.0, 9.0).is_none()
        );
        // Parallel to the plane.
        assert!(parallelogram(corner, u, v, Vec3::new(0.5, 0.5, 1.0), Vec3::X, 0.0, 9.0).is_none());
    }

    #[test]
    fn triangle_weights_and_a_shared_edge() {
        let (a, e1, e2) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let hit = triangle(a, e1, e2, Vec3::new(0.25, 0.5, 2.0), -Vec3::Z, 0.0, 9.0).unwrap();
        assert_eq!((hit.t, hit.s, hit.r), (2.0, 0.25, 0.5));
        assert!(triangle(a, e1, e2, Vec3::new(0.6, 0.6, 2.0), -Vec3::Z, 0.0, 9.0).is_none());
        // A ray down the diagonal both triangles of a unit square share
        // meets at least one of them.
        let o = Vec3::new(0.5, 0.5, 1.0);
        let first = triangle(a, e1, e2, o, -Vec3::Z, 0.0, 9.0);
        let second = triangle(
            Vec3::new(1.0, 1.0, 0.0),
            -Vec3::X,
            -Vec3::Y,
            o,
            -Vec3::Z,
            0.0,
            9.0,
        );
        assert!(first.is_some() || second.is_some());
        // NaN refuses.
        assert!(triangle(a, e1, e2, Vec3::NAN, -Vec3::Z, 0.0, 9.0).is_none());
    }

    #[test]
    fn triangle_holds_within_its_margin() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        assert!(triangle_holds(a, b, c, Vec3::new(0.2, 0.2, 0.0), 0.0));
        assert!(!triangle_holds(a, b, c, Vec3::new(0.2, -0.05, 0.0), 0.0));
        assert!(triangle_holds(a, b, c, Vec3::new(0.2, -0.05, 0.0), 0.06));
    }
}
