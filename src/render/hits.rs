//! Where an eye ray meets the scene: the march's entry points, the
//! surface a ray leaves, and the exact meeting with a sampled primitive or
//! the mesh triangle its walk reaches.

use super::anchors::Met;
use super::march::march_counting;
use super::walk::walk_to_crossing;
use super::{FrameCounts, Visibility, MARCH_COUNTS};
use crate::field::primitive::NO_TWIN;
use crate::field::{FieldGeometry, SurfaceHit};
use glam::Vec3;

/// Finds the first surface along ray `(o, d)` (unit `d`) beyond `t_min` by
/// marching through the cells of the nearest subfield and meeting each
/// candidate primitive exactly. Cost is bounded by the cells crossed.
pub fn march(geo: &FieldGeometry, o: Vec3, d: Vec3, t_min: f32) -> Option<SurfaceHit> {
    march_in(geo, o, d, t_min, NO_PRIM).0
}

/// How far a ray must travel before it can meet a surface, and how far a
/// bounce's origin is lifted off the surface it leaves.
#[inline]
pub(super) fn surface_epsilon(geo: &FieldGeometry) -> f32 {
    crate::tolerance::surface_offset(geo.grid.radius)
}

/// A hit not found by marching: [`shade`] reads a curved surface's
/// elements through the subfield nearest the ray, found only if its
/// irradiance map cannot answer.
pub(super) const UNKNOWN_SUBFIELD: usize = usize::MAX;

/// No primitive (a ray leaving none).
pub(super) const NO_PRIM: u32 = u32::MAX;

/// The primitive a ray leaving `hit` cannot meet again (a flat one, or a
/// sphere seen from outside, both convex towards the ray), or [`NO_PRIM`].
pub(super) fn left_behind(geo: &FieldGeometry, hit: &SurfaceHit) -> u32 {
    // (an outward sphere's radius is positive in `FieldGeometry::spheres`)
    let convex =
        geo.planes[hit.prim as usize] != glam::Vec4::ZERO || geo.spheres[hit.prim as usize].w > 0.0;
    if convex {
        hit.prim
    } else {
        NO_PRIM
    }
}

/// [`march`], also saying which subfield it walked, never meeting
/// primitive `leaving` (the one the ray leaves, or [`NO_PRIM`]).
pub(super) fn march_in(
    geo: &FieldGeometry,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
) -> (Option<SurfaceHit>, usize) {
    let (hit, k, _) = march_met(geo, o, d, t_min, leaving);
    (hit, k)
}

/// [`march_in`], also giving its record: the primitives whose samples it
/// tested, and whether it hit one.
pub(super) fn march_met(
    geo: &FieldGeometry,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
) -> (Option<SurfaceHit>, usize, Met) {
    let mut work = FrameCounts {
        marches: 1,
        ..FrameCounts::default()
    };
    let mut met = Met::default();
    let (hit, k) = march_counting(geo, o, d, t_min, leaving, &mut met, &mut work);
    met.hit = hit.is_some();
    if let Some(h) = &hit {
        // The primitive hit first: on a mesh, the pixels between anchors
        // walk from it (a step or two) before the samples' triangles.
        met.lead(h.prim);
    }
    MARCH_COUNTS.with(|m| {
        let mut c = m.get();
        c.add(work);
        m.set(c);
    });
    (hit, k, met)
}

/// The first surface along ray `(o, d)` beyond `t_min` that is not
/// primitive `leaving`, as `visibility` finds it, and the subfield a march
/// walked ([`UNKNOWN_SUBFIELD`] for a cast).
#[inline]
pub(super) fn find(
    geo: &FieldGeometry,
    visibility: Visibility,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
) -> (Option<SurfaceHit>, usize) {
    match visibility {
        Visibility::Exact => (cast(geo, o, d, t_min, leaving), UNKNOWN_SUBFIELD),
        Visibility::Field => march_in(geo, o, d, t_min, leaving),
    }
}

/// The first surface along ray `(o, d)` beyond `t_min`, exactly, cast
/// through [`FieldGeometry::exact_bvh`]: the side of it the ray meets (a
/// two-sided object's flipped copy where the ray meets its back), never
/// `leaving`.
pub(super) fn cast(
    geo: &FieldGeometry,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
) -> Option<SurfaceHit> {
    let side = |prim: u32, t: f32| side_met(geo, prim, o, d, t);
    let found = geo
        .exact_bvh()
        .nearest_accepted(o, d, (t_min, f32::INFINITY), |prim, t| {
            side(prim, t) != leaving
        });
    count_casts(1);
    let (prim, t) = found?;
    Some(SurfaceHit {
        t,
        point: o + d * t,
        prim: side(prim, t),
    })
}

/// Adds `n` casts to this thread's frame counts.
#[inline]
fn count_casts(n: u64) {
    MARCH_COUNTS.with(|m| {
        let mut c = m.get();
        c.casts += n;
        m.set(c);
    });
}

/// The side of primitive `prim` that ray `(o, d)` meets at `t`: a
/// two-sided object's flipped copy where the ray meets its back.
#[inline]
fn side_met(geo: &FieldGeometry, prim: u32, o: Vec3, d: Vec3, t: f32) -> u32 {
    let twin = geo.twins[prim as usize];
    if twin != NO_TWIN && front_normal(geo, prim, o + d * t).dot(d) > 0.0 {
        twin
    } else {
        prim
    }
}

/// The front normal of primitive `prim` at `p` on it: a plane's, or a
/// sphere's dividing by its (signed) radius instead of normalising.
#[inline]
pub(super) fn front_normal(geo: &FieldGeometry, prim: u32, p: Vec3) -> Vec3 {
    let plane = geo.planes[prim as usize];
    if plane != glam::Vec4::ZERO {
        return plane.truncate();
    }
    let sphere = geo.spheres[prim as usize];
    if sphere != glam::Vec4::ZERO {
        (p - sphere.truncate()) / sphere.w
    } else {
        geo.primitives[prim as usize].geometric_normal(p)
    }
}

/// Where along ray `(o, d)` it meets the plane of planar primitive `prim`
/// (`None` for a sphere, or a ray parallel to the plane).
#[inline]
pub(super) fn plane_distance(geo: &FieldGeometry, prim: u32, o: Vec3, d: Vec3) -> Option<f32> {
    let plane = geo.planes[prim as usize];
    let along = plane.truncate().dot(d);
    (along != 0.0).then(|| (plane.w - plane.truncate().dot(o)) / along)
}

/// Where ray `(o, d)` meets the surface of primitive `prim` first in
/// `(t_min, t_max)`, and which primitive it meets there: `prim` itself, or
/// for a triangle of a mesh the one a walk from it reaches.
#[inline]
pub(super) fn meet_surface(
    geo: &FieldGeometry,
    prim: u32,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<(u32, f32)> {
    if let Some(t) = meet(geo, prim, o, d, t_min, t_max) {
        return Some((prim, t));
    }
    if geo.mesh[prim as usize].alone() {
        return None;
    }
    // Where the triangle's own plane is met more than a cell beyond
    // `t_max`, the surface near it is too.
    if plane_distance(geo, prim, o, d).is_some_and(|t| t > t_max + geo.grid.h) {
        return None;
    }
    walk_to_crossing(geo, prim, o, d, &mut 0).filter(|&(_, t)| t > t_min && t < t_max)
}

/// Where ray `(o, d)` meets primitive `prim` first in `(t_min, t_max)`
/// (a sphere read from [`FieldGeometry::spheres`]).
#[inline]
pub(super) fn meet(
    geo: &FieldGeometry,
    prim: u32,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<f32> {
    let sphere = geo.spheres[prim as usize];
    if sphere != glam::Vec4::ZERO {
        crate::intersect::sphere(sphere.truncate(), sphere.w.abs(), o, d, t_min, t_max)
    } else {
        geo.primitives[prim as usize].intersect(o, d, t_min, t_max)
    }
}

/// [`cast`] for a packet of rays (at most [`crate::field::bvh::PACKET`],
/// leaving no surface, a tile of the camera's rays) cast through the
/// hierarchy together: each ray's first surface beyond `t_min`, in the
/// rays' order.
pub(super) fn cast_packet(
    geo: &FieldGeometry,
    rays: &[(Vec3, Vec3)],
    t_min: f32,
    found: &mut [Option<SurfaceHit>],
) {
    if rays.is_empty() {
        return;
    }
    let mut crossings = [None; crate::field::bvh::PACKET];
    let crossings = &mut crossings[..rays.len()];
    geo.exact_bvh().nearest_of_packet(rays, t_min, crossings);
    count_casts(rays.len() as u64);
    for ((&(o, d), crossing), out) in rays.iter().zip(crossings.iter()).zip(found) {
        *out = crossing.map(|(prim, t)| SurfaceHit {
            t,
            point: o + d * t,
            prim: side_met(geo, prim, o, d, t),
        });
    }
}
