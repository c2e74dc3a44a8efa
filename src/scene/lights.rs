//! Lights that are no surface: Mitsuba's `point`, `spot` and `directional`
//! emitters and the environment around the scene (`constant`, `envmap`):
//! the light each sends to a point, how the environment is sampled, and the
//! direct irradiance they bring to a surface element.
//!
//! Surface emitters live in the field as primitives; these cannot (a point
//! or an infinitely distant sphere has no T-intersections), so their first
//! bounce is always sampled with shadow rays, in both transports, and the
//! light they bring is then carried through the field like any other.

use crate::image::luminance;
use crate::sampling::{frame, sample_2d};
use crate::scene::texture::Bitmap;
use glam::{Mat3, Vec2, Vec3};
use std::f32::consts::PI;

/// A light at a point or at infinity in one direction (a delta light: it
/// is reached by one shadow ray, never seen or met by a ray).
#[derive(Debug, Clone, PartialEq)]
pub enum Light {
    /// Mitsuba's `point`: radiant `intensity` (W sr^-1) in every direction.
    Point {
        /// Where it is.
        position: Vec3,
        /// Radiant intensity per channel.
        intensity: Vec3,
    },
    /// Mitsuba's `spot`: a point light whose intensity falls off linearly
    /// in angle from `beam_width` to zero at `cutoff` about its axis.
    Spot(Spot),
    /// Mitsuba's `directional`: parallel light travelling along `direction`.
    Directional {
        /// The unit direction the light travels in.
        direction: Vec3,
        /// Irradiance (W m^-2) on a surface facing the light.
        irradiance: Vec3,
    },
}

/// A spot light (see [`Light::Spot`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Spot {
    /// Where it is.
    pub position: Vec3,
    /// World to the light's frame (its axis is the frame's `+z`).
    pub to_local: Mat3,
    /// Radiant intensity on the axis (W sr^-1).
    pub intensity: Vec3,
    /// Half-angle beyond which it is dark (radians).
    pub cutoff: f32,
    /// Half-angle within which it is at full intensity (radians, at most `cutoff`).
    pub beam_width: f32,
}

impl Spot {
    /// The fraction of the axis intensity sent along world direction `d`
    /// (Mitsuba's `falloff_curve`: 1 inside the beam, linear in angle to 0
    /// at the cutoff).
    pub fn falloff(&self, d: Vec3) -> f32 {
        let local = (self.to_local * d).normalize_or_zero();
        let cos = local.z;
        if cos <= self.cutoff.cos() {
            0.0
        } else if cos >= self.beam_width.cos() {
            1.0
        } else {
            ((self.cutoff - cos.clamp(-1.0, 1.0).acos()) / (self.cutoff - self.beam_width))
                .clamp(0.0, 1.0)
        }
    }
}

impl Light {
    /// From point `x`: the unit direction towards the light, the distance
    /// to it (infinite for a directional light) and the irradiance it brings
    /// to a surface at `x` facing it; `None` where it sends nothing to `x`.
    pub fn towards(&self, x: Vec3) -> Option<(Vec3, f32, Vec3)> {
        let from = |position: Vec3, intensity: Vec3| {
            let to = position - x;
            let d2 = to.length_squared();
            (d2 > 0.0).then(|| {
                let dist = d2.sqrt();
                (to / dist, dist, intensity / d2)
            })
        };
        match self {
            Light::Point {
                position,
                intensity,
            } => from(*position, *intensity),
            Light::Spot(spot) => {
                let (dir, dist, e) = from(spot.position, spot.intensity)?;
                let f = spot.falloff(-dir);
                (f > 0.0).then_some((dir, dist, e * f))
            }
            Light::Directional {
                direction,
                irradiance,
            } => Some((-*direction, f32::INFINITY, *irradiance)),
        }
    }

    /// Checks that the light is finite and physical.
    pub fn check(&self) -> Result<(), String> {
        let finite = |v: Vec3| v.is_finite() && v.min_element() >= 0.0;
        let ok = match self {
            Light::Point {
                position,
                intensity,
            } => position.is_finite() && finite(*intensity),
            Light::Spot(s) => {
                s.position.is_finite()
                    && s.to_local.is_finite()
                    && finite(s.intensity)
                    && s.cutoff > 0.0
                    && s.cutoff <= PI
                    && (0.0..=s.cutoff).contains(&s.beam_width)
            }
            Light::Directional {
                direction,
                irradiance,
            } => direction.is_normalized() && finite(*irradiance),
        };
        if ok {
            Ok(())
        } else {
            Err(format!("invalid light {self:?}"))
        }
    }
}

/// What the environment's radiance is.
#[derive(Debug, Clone, PartialEq)]
pub enum Sky {
    /// Mitsuba's `constant`: the same radiance from every direction.
    Constant(Vec3),
    /// Mitsuba's `envmap`: an equirectangular image (latitude-longitude,
    /// `+y` up in the map's frame) of linear radiance, times `scale`.
    Map {
        /// The image (row 0 looks straight up, the last row straight down,
        /// `u = 0` along `-z`, `u = 1/4` along `+x`), read as Mitsuba reads
        /// it ([`map_radiance`]).
        image: Bitmap,
        /// The factor its texels are multiplied by.
        scale: f32,
    },
}

/// Light arriving from infinitely far along every ray that leaves the
/// scene: Mitsuba's `constant` and `envmap` emitters.
#[derive(Debug, Clone, PartialEq)]
pub struct Environment {
    /// The radiance.
    pub sky: Sky,
    /// World to the map's frame (a rotation; identity for a constant sky).
    pub to_local: Mat3,
    /// For a map: the running sum of its cells' sampling weights
    /// ([`cell_weight`] plus a floor), cell by cell, row by row (the last
    /// entry the total); empty for a constant sky. Derived, not stored.
    sampler: Vec<f32>,
}

/// Each texel's sampling weight is its luminance plus this fraction of the
/// mean's, so that texels dark in the map but lit by bilinear filtering
/// from a bright neighbour are still sampled.
const SAMPLING_FLOOR: f32 = 0.01;

/// An equirectangular map's bilinear value at `uv`, as Mitsuba's envmap
/// interpolates it: columns wrap around with texel `i`'s centre at `u = (i
/// + 1/2) / width`; rows run from the top pole (`v = 0`, row 0) to the
/// bottom one (`v = 1`, the last row), texel rows on the poles.
fn map_radiance(image: &Bitmap, uv: Vec2) -> Vec3 {
    let (w, h) = (image.width as usize, image.height as usize);
    let u = uv.x - 0.5 / w as f32;
    let x = (u - u.floor()) * w as f32;
    let y = uv.y.clamp(0.0, 1.0) * (h - 1) as f32;
    let (ix, iy) = ((x as usize).min(w - 1), (y as usize).min(h - 2));
    let (fx, fy) = (x - ix as f32, y - iy as f32);
    let texel = |i: usize, j: usize| image.texels[j * w + i % w];
    let top = texel(ix, iy).lerp(texel(ix + 1, iy), fx);
    let bottom = texel(ix, iy + 1).lerp(texel(ix + 1, iy + 1), fx);
    top.lerp(bottom, fy)
}

/// Points per side of a sampling cell at which [`cell_weight`] reads the map.
const CELL_PROBES: usize = 5;

/// The sampling weight of cell `(col, row)` of a map (the uv rectangle
/// `[col, col + 1] / width x [row, row + 1] / height`): the brightest
/// luminance the map takes in it (probed on a grid, corners included, so
/// that a cell beside a bright texel, which bilinear filtering lights, is
/// weighted as bright), times the solid angle per unit of uv there.
fn cell_weight(image: &Bitmap, col: usize, row: usize) -> f32 {
    let (w, h) = (image.width as f32, image.height as f32);
    let mut brightest = 0.0f32;
    for a in 0..CELL_PROBES {
        for b in 0..CELL_PROBES {
            let step = 1.0 / (CELL_PROBES - 1) as f32;
            let uv = Vec2::new(
                (col as f32 + a as f32 * step) / w,
                (row as f32 + b as f32 * step) / h,
            );
            brightest = brightest.max(luminance(map_radiance(image, uv)));
        }
    }
    let theta = PI * (row as f32 + 0.5) / h;
    brightest.max(0.0) * theta.sin()
}

impl Environment {
    /// An environment of radiance `sky`, turned by `to_local` (world to the
    /// map's frame).
    pub fn new(sky: Sky, to_local: Mat3) -> Self {
        let sampler = match &sky {
            Sky::Constant(_) => Vec::new(),
            Sky::Map { image, .. } => {
                let (w, h) = (image.width as usize, image.height as usize);
                let weights: Vec<f32> = (0..w * h)
                    .map(|i| cell_weight(image, i % w, i / w))
                    .collect();
                let mean = weights.iter().sum::<f32>() / (w * h) as f32;
                let floor = SAMPLING_FLOOR * mean.max(1e-12);
                let mut total = 0.0f32;
                weights
                    .into_iter()
                    .map(|wt| {
                        total += wt + floor;
                        total
                    })
                    .collect()
            }
        };
        Environment {
            sky,
            to_local,
            sampler,
        }
    }

    /// The map coordinates of world direction `d`, as Mitsuba's envmap
    /// finds them: `u = atan2(x, -z) / 2 pi`, `v = acos(y) / pi` in the
    /// map's frame.
    fn uv(&self, d: Vec3) -> Vec2 {
        let l = (self.to_local * d).normalize_or_zero();
        let u = l.x.atan2(-l.z) / (2.0 * PI);
        Vec2::new(u - u.floor(), l.y.clamp(-1.0, 1.0).acos() / PI)
    }

    /// The world direction of map coordinates `uv`.
    fn direction(&self, uv: Vec2) -> Vec3 {
        let (phi, theta) = (2.0 * PI * uv.x, PI * uv.y);
        let local = Vec3::new(
            theta.sin() * phi.sin(),
            theta.cos(),
            -theta.sin() * phi.cos(),
        );
        self.to_local.transpose() * local
    }

    /// The radiance arriving along a ray travelling in direction `d` from
    /// infinitely far away, seen by looking along `d` out of the scene.
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        match &self.sky {
            Sky::Constant(l) => *l,
            Sky::Map { image, scale } => map_radiance(image, self.uv(d)) * *scale,
        }
    }

    /// Samples a direction out of the scene: a map by its brightness, a
    /// constant sky uniformly over the sphere; the direction and its
    /// density in solid angle (`None` for a degenerate sample).
    pub fn sample(&self, u: f32, v: f32) -> Option<(Vec3, f32)> {
        let Sky::Map { image, .. } = &self.sky else {
            let z = 1.0 - 2.0 * u;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * PI * v;
            return Some((Vec3::new(r * phi.cos(), r * phi.sin(), z), 0.25 / PI));
        };
        let w = image.width as usize;
        let total = *self.sampler.last()?;
        let target = u * total;
        let i = self
            .sampler
            .partition_point(|&c| c <= target)
            .min(self.sampler.len() - 1);
        let below = if i == 0 { 0.0 } else { self.sampler[i - 1] };
        let within = ((target - below) / (self.sampler[i] - below)).clamp(0.0, 1.0);
        let (col, row) = (i % w, i / w);
        let uv = Vec2::new(
            (col as f32 + within) / w as f32,
            (row as f32 + v) / image.height as f32,
        );
        let d = self.direction(uv);
        let pdf = self.pdf(d);
        (pdf > 0.0).then_some((d, pdf))
    }

    /// The density in solid angle with which [`Self::sample`] picks `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        let Sky::Map { image, .. } = &self.sky else {
            return 0.25 / PI;
        };
        let (w, h) = (image.width as usize, image.height as usize);
        let Some(&total) = self.sampler.last() else {
            return 0.0;
        };
        let uv = self.uv(d);
        let col = ((uv.x * w as f32) as usize).min(w - 1);
        let row = ((uv.y * h as f32) as usize).min(h - 1);
        let i = row * w + col;
        let below = if i == 0 { 0.0 } else { self.sampler[i - 1] };
        let p_texel = (self.sampler[i] - below) / total;
        let sin = (PI * uv.y).sin();
        if sin <= 1e-6 {
            return 0.0;
        }
        // A texel spans (2 pi / w) (pi / h) in (phi, theta): sin theta
        // of that in solid angle.
        p_texel * (w * h) as f32 / (2.0 * PI * PI * sin)
    }

    /// Checks the radiance and the frame.
    pub fn check(&self) -> Result<(), String> {
        let ok = match &self.sky {
            Sky::Constant(l) => l.is_finite() && l.min_element() >= 0.0,
            Sky::Map { image, scale } => {
                scale.is_finite()
                    && *scale >= 0.0
                    && image.width >= 2
                    && image.height >= 3
                    && image.texels.len() == (image.width * image.height) as usize
                    && image
                        .texels
                        .iter()
                        .all(|t| t.is_finite() && t.min_element() >= 0.0)
            }
        };
        let rotation =
            (self.to_local * self.to_local.transpose()).abs_diff_eq(Mat3::IDENTITY, 1e-3);
        match (ok, rotation) {
            (true, true) => Ok(()),
            (false, _) => Err(
                "the environment's radiance is negative or not finite, or its map is under 2 x 3 texels"
                    .into(),
            ),
            (true, false) => Err("the environment's frame is not a rotation".into()),
        }
    }
}

/// The lights of a scene that are no surface.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Lights {
    /// Point, spot and directional lights, in file order.
    pub delta: Vec<Light>,
    /// The environment, if any.
    pub environment: Option<Environment>,
}

impl Lights {
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.delta.is_empty() && self.environment.is_none()
    }

    /// The radiance a ray leaving the scene along `d` sees (zero without an
    /// environment).
    #[inline]
    pub fn escaped(&self, d: Vec3) -> Vec3 {
        self.environment
            .as_ref()
            .map_or(Vec3::ZERO, |e| e.radiance(d))
    }

    /// Checks every light.
    pub fn check(&self) -> Result<(), String> {
        for light in &self.delta {
            light.check()?;
        }
        self.environment.as_ref().map_or(Ok(()), |e| e.check())
    }

    /// The irradiance these lights bring straight to a point `x` of a
    /// surface with shading normal `n` and geometric normal `ng` (both
    /// facing the side lit), through shadow rays from `origin` (`x` lifted
    /// off the surface) that let `passed(origin, dir, dist)` of the light
    /// through (per channel: 0 blocked, 1 open): each delta light
    /// by one ray, the environment by `samples` rays, half by the cosine
    /// and half by the map's brightness, weighted by their mixture's
    /// density (the balance heuristic).
    pub fn irradiance_at(
        &self,
        origin: Vec3,
        (n, ng): (Vec3, Vec3),
        samples: u32,
        seed: u32,
        passed: impl Fn(Vec3, Vec3, f32) -> Vec3,
    ) -> Vec3 {
        let mut total = Vec3::ZERO;
        for light in &self.delta {
            let Some((dir, dist, e)) = light.towards(origin) else {
                continue;
            };
            let cos = n.dot(dir);
            if cos > 0.0 && ng.dot(dir) > 0.0 {
                total += e * passed(origin, dir, dist) * cos;
            }
        }
        if let Some(env) = &self.environment {
            total += environment_irradiance(env, origin, (n, ng), samples.max(1), seed, &passed);
        }
        total
    }
}

/// The environment's share of [`Lights::irradiance_at`].
fn environment_irradiance(
    env: &Environment,
    origin: Vec3,
    (n, ng): (Vec3, Vec3),
    samples: u32,
    seed: u32,
    passed: &impl Fn(Vec3, Vec3, f32) -> Vec3,
) -> Vec3 {
    let (a, b) = frame(n);
    let mapped = matches!(env.sky, Sky::Map { .. });
    let mut sum = Vec3::ZERO;
    for s in 0..samples {
        let (u, v) = sample_2d(s, samples, seed);
        // Even samples by the cosine, odd ones by the map (a constant sky:
        // all by the cosine, which is then exact up to visibility).
        let dir = if mapped && s % 2 == 1 {
            match env.sample(u, v) {
                Some((d, _)) => d,
                None => continue,
            }
        } else {
            let p = crate::sampling::concentric_disk(u, v);
            let z = (1.0 - p.length_squared()).max(0.0).sqrt();
            a * p.x + b * p.y + n * z
        };
        let cos = n.dot(dir);
        if cos <= 0.0 || ng.dot(dir) <= 0.0 {
            continue;
        }
        let pdf = if mapped {
            0.5 * (cos / PI + env.pdf(dir))
        } else {
            cos / PI
        };
        if pdf <= 0.0 {
            continue;
        }
        sum += env.radiance(dir) * passed(origin, dir, f32::INFINITY) * (cos / pdf);
    }
    sum / samples as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::texture::{Filter, Wrap};

    fn open(_: Vec3, _: Vec3, _: f32) -> Vec3 {
        Vec3::ONE
    }

    #[test]
    fn a_point_light_lights_a_plane_by_the_inverse_square_and_cosine() {
        let lights = Lights {
            delta: vec![Light::Point {
                position: Vec3::new(0.0, 2.0, 0.0),
                intensity: Vec3::splat(8.0),
            }],
            environment: None,
        };
        let x = Vec3::new(2.0, 0.0, 0.0);
        let e = lights.irradiance_at(x, (Vec3::Y, Vec3::Y), 1, 0, open);
        // d^2 = 8, cos = 2 / sqrt 8.
        let expected = 8.0 / 8.0 * (2.0 / 8f32.sqrt());
        assert!((e.x - expected).abs() < 1e-5, "{e} against {expected}");
        let shadowed = lights.irradiance_at(x, (Vec3::Y, Vec3::Y), 1, 0, |_, _, _| Vec3::ZERO);
        assert_eq!(shadowed, Vec3::ZERO);
        // From below the plane, nothing.
        let below = lights.irradiance_at(x, (-Vec3::Y, -Vec3::Y), 1, 0, open);
        assert_eq!(below, Vec3::ZERO);
    }

    #[test]
    fn a_spot_is_full_in_its_beam_linear_in_angle_and_dark_past_its_cutoff() {
        let spot = Spot {
            position: Vec3::ZERO,
            to_local: Mat3::IDENTITY,
            intensity: Vec3::ONE,
            cutoff: 20f32.to_radians(),
            beam_width: 15f32.to_radians(),
        };
        let at = |deg: f32| {
            let r = deg.to_radians();
            spot.falloff(Vec3::new(r.sin(), 0.0, r.cos()))
        };
        assert_eq!(at(0.0), 1.0);
        assert_eq!(at(14.9), 1.0);
        assert!((at(17.5) - 0.5).abs() < 1e-3, "{}", at(17.5));
        assert_eq!(at(20.1), 0.0);
        assert_eq!(spot.falloff(-Vec3::Z), 0.0);
    }

    #[test]
    fn a_directional_light_brings_its_irradiance_times_the_cosine() {
        let direction = Vec3::new(1.0, -1.0, 0.0).normalize();
        let lights = Lights {
            delta: vec![Light::Directional {
                direction,
                irradiance: Vec3::splat(2.0),
            }],
            environment: None,
        };
        let e = lights.irradiance_at(Vec3::ZERO, (Vec3::Y, Vec3::Y), 1, 0, open);
        assert!((e.x - 2.0 * 0.5f32.sqrt()).abs() < 1e-5, "{e}");
    }

    #[test]
    fn an_open_constant_sky_gives_pi_times_its_radiance() {
        let lights = Lights {
            delta: Vec::new(),
            environment: Some(Environment::new(
                Sky::Constant(Vec3::splat(0.5)),
                Mat3::IDENTITY,
            )),
        };
        let e = lights.irradiance_at(Vec3::ZERO, (Vec3::Z, Vec3::Z), 64, 7, open);
        assert!((e.x - PI * 0.5).abs() < 1e-4, "{e}");
        // Half the hemisphere blocked (everything towards +x): about half.
        let half = lights.irradiance_at(Vec3::ZERO, (Vec3::Z, Vec3::Z), 256, 7, |_, d, _| {
            Vec3::splat((d.x <= 0.0) as u8 as f32)
        });
        assert!((half.x / (PI * 0.5) - 0.5).abs() < 0.05, "{half}");
    }

    /// A map bright in one band of rows: the mixture estimate of the open
    /// hemisphere's irradiance agrees with a fine quadrature of the map.
    #[test]
    fn a_map_is_sampled_without_bias() {
        let (w, h) = (32u32, 16u32);
        let texels: Vec<Vec3> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if (4..6).contains(&y) && (8..12).contains(&x) {
                    Vec3::new(50.0, 40.0, 30.0)
                } else {
                    Vec3::splat(0.2)
                }
            })
            .collect();
        let image = Bitmap::new(w, h, texels, Filter::Bilinear, Wrap::Repeat);
        let env = Environment::new(Sky::Map { image, scale: 2.0 }, Mat3::IDENTITY);
        let n = Vec3::new(0.3, 0.8, -0.5).normalize();
        // Quadrature over the sphere in (phi, theta).
        let mut reference = Vec3::ZERO;
        let steps = 800;
        for i in 0..steps {
            for j in 0..steps / 2 {
                let uv = Vec2::new(
                    (i as f32 + 0.5) / steps as f32,
                    (j as f32 + 0.5) / (steps / 2) as f32,
                );
                let d = env.direction(uv);
                let cos = n.dot(d);
                if cos > 0.0 {
                    let dw =
                        (2.0 * PI / steps as f32) * (PI / (steps / 2) as f32) * (PI * uv.y).sin();
                    reference += env.radiance(d) * cos * dw;
                }
            }
        }
        let lights = Lights {
            delta: Vec::new(),
            environment: Some(env),
        };
        let mut estimate = Vec3::ZERO;
        let seeds = 64;
        for seed in 0..seeds {
            estimate += lights.irradiance_at(Vec3::ZERO, (n, n), 256, seed, open);
        }
        estimate /= seeds as f32;
        let error = ((estimate - reference) / reference).abs().max_element();
        assert!(error < 0.03, "{estimate} against {reference}");
    }

    #[test]
    fn the_map_is_read_as_mitsuba_reads_it() {
        let env = Environment::new(Sky::Constant(Vec3::ONE), Mat3::IDENTITY);
        // Up is the top row; -z is the map's middle column, +x a quarter on.
        assert!(env.uv(Vec3::Y).y < 1e-6);
        let minus_z = env.uv(-Vec3::Z);
        assert!(
            (minus_z.x - 0.0).abs() < 1e-6 && (minus_z.y - 0.5).abs() < 1e-6,
            "{minus_z}"
        );
        let x = env.uv(Vec3::X);
        assert!((x.x - 0.25).abs() < 1e-6, "{x}");
        for d in [Vec3::X, -Vec3::Z, Vec3::new(0.3, -0.4, 0.5).normalize()] {
            assert!(env.direction(env.uv(d)).abs_diff_eq(d, 1e-5));
        }
    }
}
