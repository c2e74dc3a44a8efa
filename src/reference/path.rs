//! One path's walk through the scene: emission met along it, the
//! environment where it leaves, its bounces (off glass, or by sampling the
//! BSDF after next-event estimation) and Russian roulette.

use super::bsdf::Bsdf;
use super::lights::mis_weight;
use super::rng::Pcg32;
use super::Tracer;
use crate::field::bvh::Hit;
use glam::Vec3;

/// Bounces after which Russian roulette starts.
const RR_DEPTH: u32 = 4;

/// A path's bounce off glass seen from `wo` (normals `(ng, ns)` on the
/// side of `wo`, which is the front where `front`): reflected with the
/// Fresnel probability (times `ks`), else transmitted (times `kt` over the
/// index ratio squared; refracted, or straight on through a pane). The new
/// direction, the throughput's factor and the side to leave from.
fn glass_bounce(
    ks: Vec3,
    glass: &crate::scene::coat::Glass,
    wo: Vec3,
    (ng, ns): (Vec3, Vec3),
    front: bool,
    rng: &mut Pcg32,
) -> (Vec3, Vec3, Vec3) {
    let reflectance = glass.reflectance(wo.dot(ns), !front);
    match glass.transmitted(wo, ns, !front) {
        Some((far, _)) if rng.next_f32() >= reflectance => {
            (far, glass.kt / glass.radiance_gain(!front), -ng)
        }
        _ => (2.0 * wo.dot(ns) * ns - wo, ks, ng),
    }
}

/// Whether a path of throughput `beta` goes on after bounce `depth`:
/// Russian roulette from [`RR_DEPTH`] on (the survivors' throughput
/// divided by their chance), and never once the throughput is gone.
fn survives(beta: &mut Vec3, depth: u32, rng: &mut Pcg32) -> bool {
    if depth >= RR_DEPTH {
        let q = beta.max_element().min(0.95);
        if !(rng.next_f32() < q) {
            return false;
        }
        *beta /= q;
    }
    beta.is_finite() && *beta != Vec3::ZERO
}

/// A path between bounces: the ray it goes on along and what it carries.
struct PathState {
    /// Where the ray starts.
    origin: Vec3,
    /// The ray's unit direction.
    dir: Vec3,
    /// The throughput so far.
    beta: Vec3,
    /// Density of the BSDF sample that produced `dir`; `None` after a
    /// delta (mirror) bounce or for the camera ray, where emitters count fully.
    bsdf_pdf: Option<f32>,
}

impl PathState {
    /// Goes on from `origin` along `dir`, the throughput times `weight`, the
    /// new direction drawn with density `bsdf_pdf`.
    fn redirect(&mut self, origin: Vec3, dir: Vec3, weight: Vec3, bsdf_pdf: Option<f32>) {
        self.beta *= weight;
        self.bsdf_pdf = bsdf_pdf;
        self.origin = origin;
        self.dir = dir;
    }
}

impl Tracer<'_> {
    /// Radiance arriving at `origin` from direction `-dir`.
    pub(super) fn radiance(&self, origin: Vec3, dir: Vec3, rng: &mut Pcg32) -> Vec3 {
        let mut l = Vec3::ZERO;
        let mut path = PathState {
            origin,
            dir: dir.normalize(),
            beta: Vec3::ONE,
            bsdf_pdf: None,
        };
        for depth in 0.. {
            let Some(hit) = self.bvh.intersect(path.origin, path.dir, f32::INFINITY) else {
                if let Some(env) = self.environment_seen(&path) {
                    l += env;
                }
                break;
            };
            if !self.scatter(&mut path, &hit, &mut l, rng) {
                break;
            }
            if !survives(&mut path.beta, depth, rng) {
                break;
            }
        }
        l
    }

    /// The environment's radiance along `path`'s ray, which leaves the scene,
    /// times the throughput and weighted against sampling the environment;
    /// `None` where the scene has no environment.
    fn environment_seen(&self, path: &PathState) -> Option<Vec3> {
        let env = self.scene.lights.environment.as_ref()?;
        let weight = mis_weight(path.bsdf_pdf, || env.pdf(path.dir));
        Some(path.beta * env.radiance(path.dir) * weight)
    }

    /// The bounce of `path` at `hit`: adds to `l` what it sees there (the
    /// emission, then next-event estimation) and turns `path` into its
    /// continuation; false where the path ends there.
    fn scatter(&self, path: &mut PathState, hit: &Hit, l: &mut Vec3, rng: &mut Pcg32) -> bool {
        let object = &self.scene.objects[hit.object as usize];
        let material = &self.scene.material_at(hit.object, hit.primitive, hit.point);
        let wo = -path.dir;
        let front = wo.dot(hit.geometric_normal) > 0.0;
        if material.is_emitter() && (front || object.two_sided) {
            let weight = mis_weight(path.bsdf_pdf, || self.light_pdf(path.origin, hit));
            *l += path.beta * material.emission * weight;
        }
        if !front && !object.two_sided {
            return false; // one-sided: the back absorbs
        }
        let (ng, ns) = if front {
            (hit.geometric_normal, hit.shading_normal)
        } else {
            (-hit.geometric_normal, -hit.shading_normal)
        };
        if let Some(glass) = material.glass() {
            // A delta bounce, so emitters met next count fully.
            let (next, weight, side) = glass_bounce(material.ks, glass, wo, (ng, ns), front, rng);
            path.redirect(hit.point + side * self.eps, next, weight, None);
            return true;
        }
        let bsdf = Bsdf::new(material, ns, wo);
        if bsdf.is_black() {
            return false;
        }
        let spawn = hit.point + ng * self.eps;

        // Next-event estimation through the non-delta lobes.
        self.next_events(path.beta, &bsdf, spawn, (ng, ns), l, rng);

        // Continue the path by sampling the BSDF.
        let Some(sample) = bsdf.sample(rng) else {
            return false;
        };
        if sample.dir.dot(ng) <= 0.0 {
            return false; // below the geometric surface
        }
        path.redirect(spawn, sample.dir, sample.weight, sample.pdf);
        true
    }

    /// Next-event estimation through the non-delta lobes of `bsdf` at `spawn`
    /// (geometric and shading normals `ng`, `ns`) for a path of throughput
    /// `beta`: one emitting surface, then the lights that are no surface,
    /// added to `l` in that order.
    fn next_events(
        &self,
        beta: Vec3,
        bsdf: &Bsdf,
        spawn: Vec3,
        (ng, ns): (Vec3, Vec3),
        l: &mut Vec3,
        rng: &mut Pcg32,
    ) {
        if bsdf.has_smooth_part() && !self.lights.is_empty() {
            *l += self.emitter_sample(beta, bsdf, spawn, (ng, ns), rng);
        }

        if bsdf.has_smooth_part() {
            *l += beta * self.other_lights(bsdf, spawn, (ng, ns), rng);
        }
    }
}
