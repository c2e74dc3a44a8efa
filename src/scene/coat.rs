//! Fresnel coats: how a material's reflection varies with angle.
//!
//! A [`Coat`] turns the [`Material`](crate::scene::Material)'s constant
//! `ks` into `ks * F(cos)`, `F` the exact unpolarised Fresnel reflectance of
//! a dielectric interface (Mitsuba's `plastic`, `roughplastic`) or of a
//! conductor of complex index `eta + i k` per channel (`conductor`,
//! `roughconductor`). Under a dielectric coat the diffuse base is seen
//! through the interface twice, as in Mitsuba 3's `plastic` (with
//! `nonlinear` false):
//!
//! `f_d = d / pi * (1 - F(cos_i)) (1 - F(cos_o)) / (eta^2 (1 - Fdr_int))`,
//!
//! where `eta^2 (1 - Fdr_int) = 1 - Fdr_ext` and `Fdr_ext` is the
//! cosine-weighted mean of `F` over the hemisphere. vlf's propagation holds
//! diffuse radiance as view-independent, so the material's `kd` is the
//! base's hemispherical albedo `d (1 - Fdr_ext)` (the incoming factor
//! `1 - F(cos_i)` replaced by its mean), and the eye multiplies the diffuse
//! radiance it reads by [`Coat::diffuse_out`], `(1 - F(cos_o)) / (1 - Fdr_ext)`.

use glam::Vec3;

/// An RGB triple (as [`crate::scene::Rgb`]).
type Rgb = Vec3;

/// The Fresnel coat of a material's reflection.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Coat {
    /// None: the specular reflectance is `ks` at every angle.
    #[default]
    None,
    /// A smooth dielectric interface over the diffuse base.
    Dielectric(Dielectric),
    /// A transparent dielectric (glass): `ks * F(cos)` reflected and
    /// `kt * (1 - F(cos))` refracted through it (see [`Glass`]).
    Glass(Glass),
    /// A conductor: `ks * F_conductor(cos)` per channel, no diffuse part.
    Conductor {
        /// Real part of the relative index of refraction, per channel (>= 0;
        /// Mitsuba's default 0 with `k` 1 is a perfect mirror).
        eta: Rgb,
        /// Imaginary part (extinction), per channel (>= 0).
        k: Rgb,
    },
}

/// A dielectric interface of relative index `eta` (interior over exterior)
/// and its diffuse Fresnel reflectance, computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dielectric {
    eta: f32,
    fdr_ext: f32,
}

impl Dielectric {
    /// The interface of relative index `eta`; `None` unless `eta` is finite and > 0.
    pub fn new(eta: f32) -> Option<Self> {
        (eta.is_finite() && eta > 0.0).then(|| Dielectric {
            eta,
            fdr_ext: diffuse_fresnel(eta),
        })
    }

    /// The relative index of refraction.
    pub fn eta(&self) -> f32 {
        self.eta
    }

    /// The cosine-weighted hemispherical mean of the Fresnel reflectance
    /// for light arriving from outside.
    pub fn fdr_ext(&self) -> f32 {
        self.fdr_ext
    }
}

/// A transparent dielectric interface: Mitsuba's `dielectric` (smooth
/// glass: light refracts through it by Snell's law) or `thindielectric` (a
/// thin pane: light passes straight through, reflected inside it any
/// number of times).
///
/// The object's front side faces the exterior; `eta` is the interior's
/// index over the exterior's. Light arriving from inside meets the relative
/// index `1 / eta`. A smooth dielectric scales the radiance it transmits by
/// `(eta_leaving / eta_arriving)^2` (radiance over `eta^2` is what a ray
/// keeps across an interface, as in Mitsuba 3's radiance mode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Glass {
    eta: f32,
    /// The cosine-weighted mean of [`Glass::reflectance`] from outside.
    /// Transmittance per channel (Mitsuba's `specular_transmittance`).
    pub kt: Rgb,
    /// A thin pane rather than the boundary of a solid.
    pub thin: bool,
    fdr_ext: f32,
}

impl Glass {
    /// Glass of relative index `eta` and transmittance `kt`; `None` unless
    /// `eta` is finite and > 0.
    pub fn new(eta: f32, kt: Rgb, thin: bool) -> Option<Self> {
        (eta.is_finite() && eta > 0.0).then(|| {
            let mut glass = Glass {
                eta,
                kt,
                thin,
                fdr_ext: 0.0,
            };
            glass.fdr_ext = hemispherical_mean(|c| [glass.reflectance(c, false); 3])[0];
            glass
        })
    }

    /// The relative index of refraction (interior over exterior).
    pub fn eta(&self) -> f32 {
        self.eta
    }

    /// The relative index light meets arriving at the side whose normal is
    /// the front's (`inside` false) or the back's (`inside` true).
    #[inline]
    pub fn eta_from(&self, inside: bool) -> f32 {
        if inside {
            1.0 / self.eta
        } else {
            self.eta
        }
    }

    /// How much the radiance of light entering the far side from the side
    /// `inside` says grows (`eta^2` of [`Glass::eta_from`]; 1 through a
    /// thin pane, which the light leaves on the same medium's side).
    #[inline]
    pub fn radiance_gain(&self, inside: bool) -> f32 {
        match self.thin {
            true => 1.0,
            false => self.eta_from(inside).powi(2),
        }
    }

    /// The reflectance of the interface for light arriving at `cos` from
    /// the side `inside` says: the Fresnel reflectance (a thin pane's,
    /// `2R / (1 + R)`, sums its inner reflections and is the same from
    /// either side).
    #[inline]
    pub fn reflectance(&self, cos: f32, inside: bool) -> f32 {
        if self.thin {
            let r = fresnel_dielectric(cos, self.eta);
            2.0 * r / (1.0 + r)
        } else {
            fresnel_dielectric(cos, self.eta_from(inside))
        }
    }

    /// Where light leaving the interface along `leaving` (on the side of
    /// normal `n`, which faces it) came through it from: the refracted
    /// direction on the far side, pointing away from the surface (`-leaving`
    /// for a thin pane), with the factor on the radiance it carried:
    /// `kt (1 - F) (eta_leaving / eta_arriving)^2`. `None` under total
    /// internal reflection. `inside` says which side `n` is.
    pub fn transmitted(&self, leaving: Vec3, n: Vec3, inside: bool) -> Option<(Vec3, Rgb)> {
        self.transmitted_share(leaving, n, inside)
            .map(|(far, share)| (far, self.kt * share))
    }

    /// [`Glass::transmitted`] before the transmittance: the far direction
    /// and `(1 - F) (eta_leaving / eta_arriving)^2`.
    pub fn transmitted_share(&self, leaving: Vec3, n: Vec3, inside: bool) -> Option<(Vec3, f32)> {
        let cos_o = leaving.dot(n).clamp(0.0, 1.0);
        if self.thin {
            let f = self.reflectance(cos_o, inside);
            return Some((-leaving, 1.0 - f));
        }
        // The light travelled from the far side (relative index eta_t over
        // eta_o = 1 / eta_from(inside)) into this one.
        let eta = self.eta_from(inside);
        let sin2_t = (1.0 - cos_o * cos_o) / (eta * eta);
        if sin2_t >= 1.0 {
            return None;
        }
        let cos_t = (1.0 - sin2_t).sqrt();
        // Snell: the far-side direction, pointing away from the surface.
        let far = -(leaving / eta) + n * (cos_o / eta - cos_t);
        let f = fresnel_dielectric(cos_o, eta);
        Some((far.normalize(), (1.0 - f) / (eta * eta)))
    }
}

impl Coat {
    /// A dielectric coat of relative index `eta`; `None` unless `eta` is finite and > 0.
    pub fn dielectric(eta: f32) -> Option<Self> {
        Dielectric::new(eta).map(Coat::Dielectric)
    }

    /// The factor on `ks` for light reflected at `cos` (the cosine between
    /// the normal and either direction; clamped to [0, 1]).
    #[inline]
    pub fn specular(&self, cos: f32) -> Rgb {
        match self {
            Coat::None => Vec3::ONE,
            Coat::Dielectric(d) => Vec3::splat(fresnel_dielectric(cos, d.eta)),
            Coat::Glass(g) => Vec3::splat(g.reflectance(cos, false)),
            Coat::Conductor { eta, k } => Vec3::new(
                fresnel_conductor(cos, eta.x, k.x),
                fresnel_conductor(cos, eta.y, k.y),
                fresnel_conductor(cos, eta.z, k.z),
            ),
        }
    }

    /// The cosine-weighted hemispherical mean of [`Coat::specular`]: the
    /// specular albedo under uniform light.
    pub fn mean_specular(&self) -> Rgb {
        match self {
            Coat::None => Vec3::ONE,
            Coat::Dielectric(d) => Vec3::splat(d.fdr_ext),
            Coat::Glass(g) => Vec3::splat(g.fdr_ext),
            Coat::Conductor { .. } => hemispherical_mean(|c| self.specular(c).to_array()).into(),
        }
    }

    /// The factor on the view-independent diffuse radiance for light leaving
    /// at `cos` from the normal: `(1 - F(cos)) / (1 - Fdr_ext)` under a
    /// dielectric, 1 otherwise. Its cosine-weighted mean is 1.
    #[inline]
    pub fn diffuse_out(&self, cos: f32) -> f32 {
        match self {
            Coat::Dielectric(d) => (1.0 - fresnel_dielectric(cos, d.eta)) / (1.0 - d.fdr_ext),
            _ => 1.0,
        }
    }

    /// Checks the indices; returns what is wrong, if anything.
    pub fn check(&self) -> Result<(), String> {
        match self {
            Coat::None => Ok(()),
            Coat::Dielectric(d) => match d.eta.is_finite() && d.eta > 0.0 {
                true => Ok(()),
                false => Err(format!("coat index eta {} is not > 0", d.eta)),
            },
            Coat::Glass(g) => {
                if !(g.eta.is_finite() && g.eta > 0.0) {
                    return Err(format!("glass index eta {} is not > 0", g.eta));
                }
                if !g.kt.is_finite() || g.kt.min_element() < 0.0 || g.kt.max_element() > 1.0 {
                    return Err(format!("glass transmittance {} is outside [0, 1]", g.kt));
                }
                Ok(())
            }
            Coat::Conductor { eta, k } => {
                if !eta.is_finite() || eta.min_element() < 0.0 {
                    return Err(format!("conductor eta {eta} is not finite and >= 0"));
                }
                if !k.is_finite() || k.min_element() < 0.0 {
                    return Err(format!("conductor k {k} is not finite and >= 0"));
                }
                Ok(())
            }
        }
    }
}

/// Unpolarised Fresnel reflectance of light arriving at `cos` (to the
/// normal) on a dielectric interface of relative index `eta` (the far side's
/// over the near side's); 1 under total internal reflection.
pub fn fresnel_dielectric(cos: f32, eta: f32) -> f32 {
    let ci = cos.clamp(0.0, 1.0);
    let sin2_t = (1.0 - ci * ci) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let ct = (1.0 - sin2_t).sqrt();
    let rs = (ci - eta * ct) / (ci + eta * ct);
    let rp = (eta * ci - ct) / (eta * ci + ct);
    0.5 * (rs * rs + rp * rp)
}

/// Unpolarised Fresnel reflectance of light arriving at `cos` on a
/// conductor of complex relative index `eta + i k` (the exact formula, as
/// Mitsuba 3's `fresnel_conductor`).
pub fn fresnel_conductor(cos: f32, eta: f32, k: f32) -> f32 {
    let ci = cos.clamp(0.0, 1.0);
    let (c2, s2) = (ci * ci, 1.0 - ci * ci);
    let s4 = s2 * s2;
    let temp = eta * eta - k * k - s2;
    let a2pb2 = (temp * temp + 4.0 * k * k * eta * eta).max(0.0).sqrt();
    let a = (0.5 * (a2pb2 + temp)).max(0.0).sqrt();
    let term1 = a2pb2 + c2;
    let term2 = 2.0 * ci * a;
    let rs = (term1 - term2) / (term1 + term2);
    let term3 = a2pb2 * c2 + s4;
    let term4 = term2 * s2;
    let rp = rs * (term3 - term4) / (term3 + term4);
    0.5 * (rs + rp)
}

/// `2 * int_0^1 f(c) c dc` per channel, by the midpoint rule in `c^2`.
fn hemispherical_mean(f: impl Fn(f32) -> [f32; 3]) -> [f32; 3] {
    const STEPS: usize = 512;
    let mut sum = [0.0f64; 3];
    for i in 0..STEPS {
        let c = ((i as f32 + 0.5) / STEPS as f32).sqrt();
        for (s, v) in sum.iter_mut().zip(f(c)) {
            *s += v as f64;
        }
    }
    sum.map(|s| (s / STEPS as f64) as f32)
}

/// The diffuse Fresnel reflectance: the cosine-weighted hemispherical mean
/// of [`fresnel_dielectric`] for relative index `eta`.
pub fn diffuse_fresnel(eta: f32) -> f32 {
    hemispherical_mean(|c| [fresnel_dielectric(c, eta); 3])[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dielectric_at_normal_incidence_is_the_closed_form() {
        for n in [1.1f32, 1.333, 1.5, 2.419] {
            let f0 = ((n - 1.0) / (n + 1.0)).powi(2);
            assert!((fresnel_dielectric(1.0, n) - f0).abs() < 1e-6, "{n}");
        }
    }

    #[test]
    fn dielectric_at_grazing_and_brewster() {
        assert!((fresnel_dielectric(0.0, 1.5) - 1.0).abs() < 1e-6);
        // At Brewster's angle tan(theta) = n the p wave vanishes: F = rs^2 / 2.
        let n = 1.5f32;
        let theta = n.atan();
        let (ci, ct) = (theta.cos(), (theta.sin() / n).asin().cos());
        let rs = (ci - n * ct) / (ci + n * ct);
        assert!((fresnel_dielectric(ci, n) - 0.5 * rs * rs).abs() < 1e-6);
        // From the dense side beyond the critical angle: total reflection.
        assert_eq!(fresnel_dielectric(0.5, 1.0 / 1.5), 1.0);
    }

    #[test]
    fn conductor_at_normal_incidence_is_the_closed_form() {
        for (n, k) in [(0.2f32, 3.9f32), (1.5, 0.0), (2.4, 4.5), (0.14, 3.98)] {
            let f0 = ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
            assert!((fresnel_conductor(1.0, n, k) - f0).abs() < 1e-5, "{n} {k}");
        }
    }

    #[test]
    fn conductor_without_extinction_is_a_dielectric() {
        for c in [0.05f32, 0.3, 0.7, 0.95] {
            let (a, b) = (fresnel_conductor(c, 1.5, 0.0), fresnel_dielectric(c, 1.5));
            assert!((a - b).abs() < 1e-5, "{c}: {a} {b}");
        }
        assert!((fresnel_conductor(0.0, 0.2, 3.9) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn diffuse_fresnel_matches_its_reciprocity_and_known_values() {
        // eta^2 (1 - Fdr_int) = 1 - Fdr_ext: light crossing the interface
        // either way (Mitsuba's plastic uses the left side).
        for eta in [1.2f32, 1.49, 2.0] {
            let (ext, int) = (diffuse_fresnel(eta), diffuse_fresnel(1.0 / eta));
            assert!(
                (eta * eta * (1.0 - int) - (1.0 - ext)).abs() < 2e-3,
                "{eta}"
            );
        }
        // For eta = 1.5 the external diffuse reflectance is about 0.092.
        assert!((diffuse_fresnel(1.5) - 0.0918).abs() < 2e-3);
    }

    #[test]
    fn diffuse_out_has_unit_mean_and_falls_at_grazing() {
        let coat = Coat::dielectric(1.49).unwrap();
        let mean = hemispherical_mean(|c| [coat.diffuse_out(c); 3])[0];
        assert!((mean - 1.0).abs() < 1e-4, "{mean}");
        assert!(coat.diffuse_out(1.0) > 1.0 && coat.diffuse_out(0.05) < 0.5);
        assert_eq!(Coat::None.diffuse_out(0.3), 1.0);
    }

    #[test]
    fn bad_indices_are_refused() {
        assert!(Coat::dielectric(0.0).is_none());
        assert!(Coat::dielectric(f32::NAN).is_none());
        let bad = Coat::Conductor {
            eta: Vec3::new(0.2, -1.0, 1.0),
            k: Vec3::ONE,
        };
        assert!(bad.check().unwrap_err().contains("eta"));
    }
}
