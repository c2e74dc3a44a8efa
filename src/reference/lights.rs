//! The reference's lights: the emitting surfaces as the light sampler sees
//! them, sampling one and the density of having sampled it, next-event
//! estimation of the emitters and of the lights that are no surface, and
//! the power heuristic that weighs light samples against the BSDF's.

use super::bsdf::Bsdf;
use super::rng::Pcg32;
use super::Tracer;
use crate::field::bvh::Hit;
use crate::scene::{Scene, Shape};
use glam::Vec3;

/// One emitter as the light sampler sees it.
#[derive(Debug, Clone)]
pub(super) enum Light {
    Sphere {
        center: Vec3,
        radius: f32,
        emission: Vec3,
    },
    Rect {
        origin: Vec3,
        edge_u: Vec3,
        edge_v: Vec3,
        normal: Vec3,
        area: f32,
        emission: Vec3,
        two_sided: bool,
    },
    Mesh {
        object: usize,
        /// Cumulative triangle areas, the last being the total.
        cdf: Vec<f32>,
        emission: Vec3,
        two_sided: bool,
    },
}

/// A sampled direction towards an emitter.
struct LightSample {
    dir: Vec3,
    dist: f32,
    emission: Vec3,
    /// Solid-angle density, including the choice of the emitter.
    pdf: f32,
}

/// The emitting surfaces of `scene` as lights, and for each object its index
/// among them, if it emits.
pub(super) fn emitters(scene: &Scene) -> (Vec<Light>, Vec<Option<usize>>) {
    let mut lights = Vec::new();
    let mut light_of = vec![None; scene.objects.len()];
    for (i, object) in scene.objects.iter().enumerate() {
        let m = &object.material;
        if !m.is_emitter() {
            continue;
        }
        light_of[i] = Some(lights.len());
        lights.push(match &object.shape {
            Shape::Sphere { center, radius } => Light::Sphere {
                center: *center,
                radius: *radius,
                emission: m.emission,
            },
            Shape::Rectangle {
                origin,
                edge_u,
                edge_v,
            } => Light::Rect {
                origin: *origin,
                edge_u: *edge_u,
                edge_v: *edge_v,
                normal: edge_u.cross(*edge_v).normalize(),
                area: edge_u.cross(*edge_v).length(),
                emission: m.emission,
                two_sided: object.two_sided,
            },
            Shape::Mesh(mesh) => {
                let mut total = 0.0f32;
                let cdf = (0..mesh.triangles.len())
                    .map(|t| {
                        let [a, b, c] = mesh.corners(t);
                        total += 0.5 * (b - a).cross(c - a).length();
                        total
                    })
                    .collect();
                Light::Mesh {
                    object: i,
                    cdf,
                    emission: m.emission,
                    two_sided: object.two_sided,
                }
            }
        });
    }
    (lights, light_of)
}

impl Tracer<'_> {
    /// Next-event estimation of one emitting surface at `spawn` (geometric
    /// and shading normals `ng`, `ns`) for a path of throughput `beta`: a
    /// point on one emitter, weighted against the BSDF's sampling by the
    /// power heuristic (zero where it is blocked or below the surface).
    pub(super) fn emitter_sample(
        &self,
        beta: Vec3,
        bsdf: &Bsdf,
        spawn: Vec3,
        (ng, ns): (Vec3, Vec3),
        rng: &mut Pcg32,
    ) -> Vec3 {
        let Some(s) = self.sample_light(spawn, rng) else {
            return Vec3::ZERO;
        };
        if s.dir.dot(ng) <= 0.0 {
            return Vec3::ZERO;
        }
        let f = bsdf.eval(s.dir);
        if f == Vec3::ZERO
            || self.bvh.occluded(
                spawn,
                s.dir,
                s.dist * (1.0 - crate::tolerance::PATH_SHADOW_SHORTFALL),
            )
        {
            return Vec3::ZERO;
        }
        let weight = power_heuristic(s.pdf, bsdf.pdf(s.dir));
        beta * f * s.dir.dot(ns) * s.emission * (weight / s.pdf)
    }

    /// Next-event estimation of the lights that are no surface at `spawn`
    /// (geometric and shading normals `ng`, `ns`): every point, spot and
    /// directional light by its one shadow ray, the environment by one
    /// sample of its own, weighted against the BSDF's by the power heuristic.
    pub(super) fn other_lights(
        &self,
        bsdf: &Bsdf,
        spawn: Vec3,
        (ng, ns): (Vec3, Vec3),
        rng: &mut Pcg32,
    ) -> Vec3 {
        let lights = &self.scene.lights;
        let mut l = Vec3::ZERO;
        for light in &lights.delta {
            let Some((dir, dist, e)) = light.towards(spawn) else {
                continue;
            };
            if dir.dot(ng) > 0.0 {
                let f = bsdf.eval(dir);
                let reach = if dist.is_finite() {
                    dist * (1.0 - crate::tolerance::PATH_SHADOW_SHORTFALL)
                } else {
                    f32::MAX
                };
                if f != Vec3::ZERO && !self.bvh.occluded(spawn, dir, reach) {
                    l += f * dir.dot(ns) * e;
                }
            }
        }
        if let Some(env) = &lights.environment {
            let (u, v) = (rng.next_f32(), rng.next_f32());
            if let Some((dir, pdf)) = env.sample(u, v) {
                if dir.dot(ng) > 0.0 {
                    let f = bsdf.eval(dir);
                    if f != Vec3::ZERO && !self.bvh.occluded(spawn, dir, f32::MAX) {
                        let weight = power_heuristic(pdf, bsdf.pdf(dir));
                        l += f * dir.dot(ns) * env.radiance(dir) * (weight / pdf);
                    }
                }
            }
        }
        l
    }

    /// Samples a point on one emitter, chosen uniformly, as seen from `x`.
    fn sample_light(&self, x: Vec3, rng: &mut Pcg32) -> Option<LightSample> {
        let n = self.lights.len();
        let pick = ((rng.next_f32() * n as f32) as usize).min(n - 1);
        let select = 1.0 / n as f32;
        let (u1, u2) = (rng.next_f32(), rng.next_f32());
        match &self.lights[pick] {
            Light::Sphere {
                center,
                radius,
                emission,
            } => {
                let s = crate::sampling::toward_sphere(x, *center, *radius, u1, u2)?;
                Some(LightSample {
                    dir: s.dir,
                    dist: s.dist,
                    emission: *emission,
                    pdf: select / s.solid_angle,
                })
            }
            Light::Rect {
                origin,
                edge_u,
                edge_v,
                normal,
                area,
                emission,
                two_sided,
            } => {
                let p = *origin + *edge_u * u1 + *edge_v * u2;
                area_sample(x, p, *normal, *area, *emission, *two_sided, select)
            }
            Light::Mesh {
                object,
                cdf,
                emission,
                two_sided,
            } => {
                let Shape::Mesh(mesh) = &self.scene.objects[*object].shape else {
                    return None;
                };
                let total = *cdf.last()?;
                let target = u1 * total;
                let t = cdf.partition_point(|&c| c <= target).min(cdf.len() - 1);
                let [a, b, c] = mesh.corners(t);
                let su = u2.sqrt();
                let v = rng.next_f32();
                let p = a * (1.0 - su) + b * (su * (1.0 - v)) + c * (su * v);
                let normal = (b - a).cross(c - a).normalize_or_zero();
                area_sample(x, p, normal, total, *emission, *two_sided, select)
            }
        }
    }

    /// The solid-angle density with which [`Self::sample_light`] from `x`
    /// would have produced `hit` (on an emitter).
    pub(super) fn light_pdf(&self, x: Vec3, hit: &Hit) -> f32 {
        let Some(index) = self.light_of[hit.object as usize] else {
            return 0.0;
        };
        let select = 1.0 / self.lights.len() as f32;
        let area_pdf = |area: f32| {
            let d = hit.point - x;
            let cos = (d.normalize().dot(hit.geometric_normal)).abs();
            if cos > 0.0 {
                select * d.length_squared() / (cos * area)
            } else {
                0.0
            }
        };
        match &self.lights[index] {
            Light::Sphere { center, radius, .. } => {
                crate::sampling::sphere_solid_angle(x, *center, *radius)
                    .map_or(0.0, |solid_angle| select / solid_angle)
            }
            Light::Rect { area, .. } => area_pdf(*area),
            Light::Mesh { cdf, .. } => area_pdf(cdf.last().copied().unwrap_or(0.0)),
        }
    }
}

/// A light sample at point `p` (front normal `normal`) of an emitter of total `area`.
fn area_sample(
    x: Vec3,
    p: Vec3,
    normal: Vec3,
    area: f32,
    emission: Vec3,
    two_sided: bool,
    select: f32,
) -> Option<LightSample> {
    let to = p - x;
    let dist2 = to.length_squared();
    let dist = dist2.sqrt();
    if !(dist > 0.0) {
        return None;
    }
    let dir = to / dist;
    let cos = -dir.dot(normal);
    if !two_sided && cos <= 0.0 {
        return None; // the back of a one-sided emitter emits nothing
    }
    let cos = cos.abs();
    if !(cos > 1e-7) {
        return None;
    }
    Some(LightSample {
        dir,
        dist,
        emission,
        pdf: select * dist2 / (cos * area),
    })
}

/// The power heuristic (exponent 2): the weight of a sample of density `a`
/// against another strategy's density `b`.
fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// The weight of a light met by a BSDF sample of density `bsdf_pdf` against
/// sampling it directly (density `light_pdf`) by the power heuristic; 1 where
/// there is no such density (`None`: after a delta bounce or for the camera
/// ray), where lights count fully.
pub(super) fn mis_weight(bsdf_pdf: Option<f32>, light_pdf: impl FnOnce() -> f32) -> f32 {
    match bsdf_pdf {
        None => 1.0,
        Some(pb) => power_heuristic(pb, light_pdf()),
    }
}
