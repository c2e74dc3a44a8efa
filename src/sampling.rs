//! Deterministic sampling shared by the transport, the eye and the
//! reference path tracer: a hash, a scrambled low-discrepancy 2D sequence,
//! the concentric map of the square onto the disk (a lens), the glossy
//! lobe's directions, and directions toward a spherical emitter.

use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// Deterministic low-discrepancy point `i` of `n` in [0,1)^2, scrambled by `seed`.
#[inline]
pub fn sample_2d(i: u32, n: u32, seed: u32) -> (f32, f32) {
    let u = (i as f32 + 0.5) / n as f32;
    let v = radical_inverse(i);
    let r1 = (hash(seed) >> 8) as f32 / (1u32 << 24) as f32;
    let r2 = (hash(seed ^ 0x9e37_79b9) >> 8) as f32 / (1u32 << 24) as f32;
    ((u + r1).fract(), (v + r2).fract())
}

#[inline]
fn radical_inverse(mut i: u32) -> f32 {
    i = i.reverse_bits();
    (i >> 8) as f32 / (1u32 << 24) as f32
}

/// A 32-bit integer hash (lowbias32).
#[inline]
pub fn hash(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Orthonormal frame around unit `n`.
#[inline]
pub fn frame(n: Vec3) -> (Vec3, Vec3) {
    n.any_orthonormal_pair()
}

/// The directions of a glossy lobe's `count` samples (those
/// [`glossy_direction`] keeps above the surface), in sample order.
pub fn glossy_directions(
    n: Vec3,
    out: Vec3,
    alpha: f32,
    count: u32,
    seed: u32,
) -> impl Iterator<Item = Vec3> {
    (0..count).filter_map(move |s| glossy_direction(n, out, alpha, s, count, seed))
}

/// Direction `i` of `count` samples of the glossy lobe (Beckmann roughness
/// `alpha`) around the mirror direction of `out` about `n`; `None` below the
/// horizon. Deterministic in `(i, seed)`.
pub fn glossy_direction(
    n: Vec3,
    out: Vec3,
    alpha: f32,
    i: u32,
    count: u32,
    seed: u32,
) -> Option<Vec3> {
    let (u, v) = sample_2d(i, count, seed);
    // Beckmann half-vector: tan^2 theta = -alpha^2 ln(1 - u).
    let tan2 = -alpha * alpha * (1.0 - u).max(1e-7).ln();
    let cos_t = 1.0 / (1.0 + tan2).sqrt();
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = 2.0 * PI * v;
    let (a, b) = frame(n);
    let half = (a * (sin_t * phi.cos()) + b * (sin_t * phi.sin()) + n * cos_t).normalize();
    let r = 2.0 * out.dot(half) * half - out;
    (r.dot(n) > 0.0).then_some(r)
}

/// Shirley-Chiu mapping of the unit square onto the unit disk.
pub fn concentric_disk(u: f32, v: f32) -> Vec2 {
    let a = 2.0 * u - 1.0;
    let b = 2.0 * v - 1.0;
    if a == 0.0 && b == 0.0 {
        return Vec2::ZERO;
    }
    let (r, phi) = if a.abs() > b.abs() {
        (a, std::f32::consts::FRAC_PI_4 * (b / a))
    } else {
        (
            b,
            std::f32::consts::FRAC_PI_2 - std::f32::consts::FRAC_PI_4 * (a / b),
        )
    };
    Vec2::new(r * phi.cos(), r * phi.sin())
}

/// A direction toward a sphere, uniform in the cone the sphere subtends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConeSample {
    /// Unit direction from the point seeing the sphere.
    pub dir: Vec3,
    /// Distance along `dir` to the sphere's near side.
    pub dist: f32,
    /// The cone's solid angle (one over the sample's density).
    pub solid_angle: f32,
}

/// `1 - cos` of the half-angle of the cone that the sphere `(center,
/// radius)` subtends at `x`, in the form that keeps its digits for a small
/// or far sphere; `None` from inside the sphere (or on it).
#[inline]
fn cone_one_minus_cos(x: Vec3, center: Vec3, radius: f32) -> Option<f32> {
    let sin2_max = radius * radius / (center - x).length_squared();
    // Also refuses NaN (a point at the centre of a sphere of radius 0).
    if sin2_max.is_nan() || sin2_max >= 1.0 {
        return None;
    }
    Some(sin2_max / (1.0 + (1.0 - sin2_max).sqrt()))
}

/// The solid angle of the sphere `(center, radius)` seen from `x` outside
/// it (`None` from inside).
#[inline]
pub fn sphere_solid_angle(x: Vec3, center: Vec3, radius: f32) -> Option<f32> {
    cone_one_minus_cos(x, center, radius).map(|w| 2.0 * PI * w)
}

/// A direction from `x` toward the sphere `(center, radius)`, uniform in
/// solid angle over the cone it subtends, from two uniform numbers in
/// `[0, 1)`; `None` from inside the sphere.
pub fn toward_sphere(x: Vec3, center: Vec3, radius: f32, u: f32, v: f32) -> Option<ConeSample> {
    let one_minus_cos_max = cone_one_minus_cos(x, center, radius)?;
    let to_center = center - x;
    let axis = to_center.normalize();
    // 1 - cos(theta) uniform in [0, 1 - cos_max].
    let one_minus_cos = u * one_minus_cos_max;
    let cos = 1.0 - one_minus_cos;
    let sin = (one_minus_cos * (2.0 - one_minus_cos)).max(0.0).sqrt();
    let phi = 2.0 * PI * v;
    let (a, b) = frame(axis);
    let dir = (a * (sin * phi.cos()) + b * (sin * phi.sin()) + axis * cos).normalize();
    // A direction at the cone's rim grazes the sphere: where rounding
    // puts it just outside, the distance is the tangent point's.
    let dist = crate::intersect::sphere_roots(center, radius, x, dir)
        .map_or_else(|| to_center.dot(dir), |(near, _)| near);
    Some(ConeSample {
        dir,
        dist,
        solid_angle: 2.0 * PI * one_minus_cos_max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glossy_lobe_concentrates_near_mirror() {
        let n = Vec3::Z;
        let out = Vec3::new(0.5, 0.0, 0.8660254);
        let mirror = Vec3::new(-0.5, 0.0, 0.8660254);
        let mut mean_cos = 0.0;
        for i in 0..64 {
            let r = glossy_direction(n, out, 0.1, i, 64, 7).unwrap();
            mean_cos += r.dot(mirror) / 64.0;
        }
        assert!(mean_cos > 0.97, "{mean_cos}");
    }

    #[test]
    fn directions_toward_a_sphere_fill_its_cone_and_land_on_it() {
        let (x, center, radius) = (Vec3::ZERO, Vec3::new(0.0, 3.0, 4.0), 1.5);
        // Closed form: 2 pi (1 - sqrt(1 - r^2 / d^2)).
        let want = 2.0 * PI * (1.0 - (1.0f32 - 1.5 * 1.5 / 25.0).sqrt());
        let solid_angle = sphere_solid_angle(x, center, radius).unwrap();
        assert!((solid_angle - want).abs() < 1e-6 * want);
        let mut rim = 0.0f32;
        for i in 0..256 {
            let (u, v) = sample_2d(i, 256, 7);
            let s = toward_sphere(x, center, radius, u, v).unwrap();
            assert_eq!(s.solid_angle, solid_angle);
            let on = x + s.dir * s.dist;
            assert!(((on - center).length() - radius).abs() < 1e-5, "{i}: {on}");
            assert!((on - center).dot(s.dir) <= 1e-5, "{i}: the far side");
            rim = rim.max(s.dir.angle_between(center.normalize()));
        }
        // The samples reach close to the cone's rim (sin = r / d).
        assert!(rim > 0.95 * (radius / 5.0).asin(), "{rim}");
        assert!(toward_sphere(center, center, radius, 0.5, 0.5).is_none());
    }
}
