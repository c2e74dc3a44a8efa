//! The reference's material model at one shading point: Lambertian diffuse
//! plus an ideal mirror or Mitsuba's rough conductor (Beckmann, Smith G1 by
//! Mitsuba's rational approximation), under an optional coat; evaluation,
//! densities and sampling.

use super::rng::Pcg32;
use crate::sampling::concentric_disk;
use crate::scene::Material;
use glam::Vec3;
use std::f32::consts::{FRAC_1_PI, PI};

/// A sampled continuation of a path.
pub(super) struct BsdfSample {
    /// The new direction.
    pub(super) dir: Vec3,
    /// `f * cos / pdf`, or `ks / p` for the mirror.
    pub(super) weight: Vec3,
    /// Solid-angle density of the smooth lobes; `None` for the mirror.
    pub(super) pdf: Option<f32>,
}

/// The vlf material at one shading point, facing `wo`.
pub(super) struct Bsdf {
    /// `kd` times the coat's outgoing factor at `wo`.
    kd: Vec3,
    /// `ks` times the coat's Fresnel reflectance at `wo`.
    ks: Vec3,
    /// The material's own `ks`.
    ks_base: Vec3,
    /// The coat (exact here: Fresnel at the half vector for a glossy lobe,
    /// at the incoming angle for the diffuse base).
    coat: crate::scene::Coat,
    alpha: f32,
    n: Vec3,
    wo: Vec3,
    cos_o: f32,
    /// Probability of choosing the specular lobe.
    p_spec: f32,
}

impl Bsdf {
    /// The material `m` at a point of shading normal `n`, seen from `wo`.
    pub(super) fn new(m: &Material, n: Vec3, wo: Vec3) -> Bsdf {
        let (wd, ws) = (mean(m.kd), mean(m.ks));
        let p_spec = if wd + ws > 0.0 { ws / (wd + ws) } else { 0.0 };
        let cos_o = wo.dot(n);
        Bsdf {
            kd: m.kd * m.diffuse_out(cos_o),
            ks: m.specular_at(cos_o),
            ks_base: m.ks,
            coat: m.coat,
            alpha: m.glossiness,
            n,
            wo,
            cos_o,
            p_spec,
        }
    }

    /// Nothing is reflected (black material, or `wo` below the shading normal).
    pub(super) fn is_black(&self) -> bool {
        (self.kd + self.ks).max_element() <= 0.0 || self.cos_o <= 0.0
    }

    fn glossy(&self) -> bool {
        self.alpha > 0.0 && self.ks.max_element() > 0.0
    }

    /// Whether some lobe is not a delta (so light sampling can help).
    pub(super) fn has_smooth_part(&self) -> bool {
        self.kd.max_element() > 0.0 || self.glossy()
    }

    /// The smooth lobes' BSDF value (without the cosine) for incident `wi`.
    pub(super) fn eval(&self, wi: Vec3) -> Vec3 {
        let cos_i = wi.dot(self.n);
        if cos_i <= 0.0 || self.cos_o <= 0.0 {
            return Vec3::ZERO;
        }
        let mut f = self.kd * (FRAC_1_PI * self.coat.diffuse_out(cos_i));
        if self.glossy() {
            let h = (wi + self.wo).normalize();
            let d = beckmann_d(h.dot(self.n), self.alpha);
            let g = self.smith_g1(self.wo, h) * self.smith_g1(wi, h);
            let ks = match self.coat {
                crate::scene::Coat::None => self.ks,
                coat => self.ks_base * coat.specular(self.wo.dot(h)),
            };
            f += ks * (d * g / (4.0 * cos_i * self.cos_o));
        }
        f
    }

    /// Solid-angle density with which [`Self::sample`] produces `wi` through the smooth lobes.
    pub(super) fn pdf(&self, wi: Vec3) -> f32 {
        let cos_i = wi.dot(self.n);
        if cos_i <= 0.0 {
            return 0.0;
        }
        let mut pdf = (1.0 - self.p_spec) * cos_i * FRAC_1_PI;
        if self.glossy() {
            let h = (wi + self.wo).normalize();
            let cos_h = h.dot(self.n);
            let wo_h = self.wo.dot(h);
            if cos_h > 0.0 && wo_h > 0.0 {
                pdf += self.p_spec * beckmann_d(cos_h, self.alpha) * cos_h / (4.0 * wo_h);
            }
        }
        pdf
    }

    /// Samples a continuation: a lobe chosen by `p_spec`, then its direction.
    pub(super) fn sample(&self, rng: &mut Pcg32) -> Option<BsdfSample> {
        let (u0, u1, u2) = (rng.next_f32(), rng.next_f32(), rng.next_f32());
        let (a, b) = self.n.any_orthonormal_pair();
        let wi = if u0 < self.p_spec {
            if !self.glossy() {
                return Some(BsdfSample {
                    dir: 2.0 * self.cos_o * self.n - self.wo,
                    weight: self.ks / self.p_spec,
                    pdf: None,
                });
            }
            // Beckmann normal sampling: tan^2 = -alpha^2 ln(1 - u), uniform azimuth.
            let tan2 = -self.alpha * self.alpha * (1.0 - u1).ln();
            let cos = 1.0 / (1.0 + tan2).sqrt();
            let sin = (1.0 - cos * cos).max(0.0).sqrt();
            let phi = 2.0 * PI * u2;
            let m = a * (sin * phi.cos()) + b * (sin * phi.sin()) + self.n * cos;
            let wo_m = self.wo.dot(m);
            if wo_m <= 0.0 {
                return None;
            }
            2.0 * wo_m * m - self.wo
        } else {
            // Cosine-weighted hemisphere.
            let d = concentric_disk(u1, u2);
            let z = (1.0 - d.length_squared()).max(0.0).sqrt();
            a * d.x + b * d.y + self.n * z
        };
        let pdf = self.pdf(wi);
        if !(pdf > 0.0) {
            return None;
        }
        let f = self.eval(wi);
        Some(BsdfSample {
            dir: wi,
            weight: f * (wi.dot(self.n) / pdf),
            pdf: Some(pdf),
        })
    }

    /// Mitsuba 3's Smith G1 for Beckmann: its rational approximation.
    fn smith_g1(&self, v: Vec3, m: Vec3) -> f32 {
        let cos = v.dot(self.n);
        if v.dot(m) * cos <= 0.0 {
            return 0.0;
        }
        let sin2 = (1.0 - cos * cos).max(0.0);
        if sin2 == 0.0 {
            return 1.0;
        }
        // a = 1 / (alpha tan(theta))
        let a = cos / (self.alpha * sin2.sqrt());
        if a >= 1.6 {
            1.0
        } else {
            (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
        }
    }
}

/// The Beckmann distribution `D(m)` for `cos = m . n`.
fn beckmann_d(cos: f32, alpha: f32) -> f32 {
    if cos <= 0.0 {
        return 0.0;
    }
    let c2 = cos * cos;
    let tan2 = (1.0 - c2) / c2;
    let d = (-tan2 / (alpha * alpha)).exp() / (PI * alpha * alpha * c2 * c2);
    if d * cos > 1e-20 {
        d
    } else {
        0.0
    }
}

fn mean(v: Vec3) -> f32 {
    (v.x + v.y + v.z) / 3.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// Monte Carlo integral of `f cos / pdf` over the sampling: the albedo.
    fn albedo(m: &Material, cos_o: f32) -> Vec3 {
        let n = Vec3::Z;
        let wo = Vec3::new((1.0 - cos_o * cos_o).sqrt(), 0.0, cos_o);
        let bsdf = Bsdf::new(m, n, wo);
        let mut rng = Pcg32::new(1, 2);
        let count = 200_000;
        let mut sum = DVec3::ZERO;
        for _ in 0..count {
            if let Some(s) = bsdf.sample(&mut rng) {
                sum += s.weight.as_dvec3();
            }
        }
        (sum / count as f64).as_vec3()
    }

    #[test]
    fn lobes_conserve_energy_and_sampling_matches_eval() {
        let diffuse = Material::diffuse(Vec3::splat(0.8));
        assert!(
            (albedo(&diffuse, 0.7) - Vec3::splat(0.8))
                .abs()
                .max_element()
                < 0.01
        );
        let mirror = Material {
            kd: Vec3::splat(0.3),
            ks: Vec3::splat(0.6),
            ..Material::black()
        };
        assert!(
            (albedo(&mirror, 0.5) - Vec3::splat(0.9))
                .abs()
                .max_element()
                < 0.01
        );
        // A smooth rough conductor loses little energy at normal incidence.
        let glossy = Material {
            ks: Vec3::ONE,
            glossiness: 0.1,
            ..Material::black()
        };
        let a = albedo(&glossy, 0.9).x;
        assert!(a > 0.95 && a < 1.01, "albedo {a}");

        // The sampled density integrates the pdf over the hemisphere to at most one,
        // and `weight == f cos / pdf` agrees with estimating by uniform directions.
        let mixed = Material {
            kd: Vec3::splat(0.4),
            ks: Vec3::splat(0.5),
            glossiness: 0.3,
            ..Material::black()
        };
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let bsdf = Bsdf::new(&mixed, Vec3::Z, wo);
        let mut rng = Pcg32::new(3, 4);
        let (mut pdf_sum, mut albedo_uniform) = (0.0f64, 0.0f64);
        let count = 400_000;
        for _ in 0..count {
            let z = rng.next_f32();
            let phi = 2.0 * PI * rng.next_f32();
            let r = (1.0 - z * z).sqrt();
            let wi = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            pdf_sum += (bsdf.pdf(wi) * 2.0 * PI) as f64;
            albedo_uniform += (bsdf.eval(wi).x * z * 2.0 * PI) as f64;
        }
        let pdf_mass = pdf_sum / count as f64;
        assert!(
            pdf_mass < 1.01 && pdf_mass > 0.9,
            "pdf integrates to {pdf_mass}"
        );
        let sampled = albedo(&mixed, 0.8).x as f64;
        let uniform = albedo_uniform / count as f64;
        assert!((sampled - uniform).abs() < 0.01, "{sampled} vs {uniform}");
    }
}
