//! Deterministic sampling shared by the transport, the eye and the
//! reference path tracer: a hash, a scrambled low-discrepancy 2D sequence,
//! the concentric map of the square onto the disk (a lens), and the glossy
//! lobe's directions.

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
}
