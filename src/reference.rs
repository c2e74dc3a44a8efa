//! An unbiased path tracer over the scene model: ground truth where no
//! external reference exists.
//!
//! This module owns light transport by Monte Carlo, independent of the light
//! field: it shares only [`Scene`], [`View`], [`Image`] and the ray caster
//! ([`Bvh`]) with the rest of vlf, so that its images can judge the field's.
//!
//! The material model matches Mitsuba 3 on the scenes of `../shared/scenes`:
//! - `kd`: Lambertian, one-sided (light arriving at the back of a surface
//!   that is not `two_sided` is absorbed);
//! - `ks` with `glossiness == 0`: an ideal mirror with `F = ks`;
//! - `ks` with `glossiness = alpha > 0`: Mitsuba's `roughconductor` with
//!   `material="none"`: Beckmann distribution, Smith shadowing with Mitsuba's
//!   rational approximation of G1, `F = ks`;
//! - `emission`: diffuse emission from the front side (both sides if
//!   `two_sided`); spheres emit outwards.
//!
//! Next-event estimation samples one emitter uniformly, then the visible cone
//! of a sphere or the area of a rectangle or triangle (by area within a mesh),
//! combined with BSDF sampling by the power heuristic; every point, spot and
//! directional light is reached by its shadow ray, and the environment
//! (seen along every ray that leaves the scene) by one sample of its own
//! (a map by its brightness), weighted against the BSDF's the same way. Paths end by Russian
//! roulette only (Mitsuba's `max_depth = -1`). Pixel samples are uniform over
//! the pixel (box filter) and over the lens disk.
//!
//! Every sample draws from its own PCG32 stream seeded by (pixel, sample), and
//! each pixel sums its samples in order, so an image is the same bytes for
//! any number of threads.

// `!(x > 0.0)` is meant: it also refuses NaN, which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::field::bvh::{Bvh, Hit};
use crate::image::Image;
use crate::sampling::concentric_disk;
use crate::scene::{Material, Scene, Shape, View};
use glam::{DVec3, Vec2, Vec3};
use rayon::prelude::*;
use std::f32::consts::{FRAC_1_PI, PI};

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

/// Renders `view` of `scene` with `spp` samples per pixel (0 gives a black image).
///
/// Rows are traced in parallel; `progress`, if given, advances by one per row.
pub fn render(
    scene: &Scene,
    view: &View,
    spp: u32,
    progress: Option<&indicatif::ProgressBar>,
) -> Image {
    let tracer = Tracer::new(scene);
    let (w, h) = (view.width, view.height);
    let rows: Vec<Vec<Vec3>> = (0..h)
        .into_par_iter()
        .map(|y| {
            let row = (0..w)
                .map(|x| {
                    let pixel = y as u64 * w as u64 + x as u64;
                    let mut sum = DVec3::ZERO;
                    for s in 0..spp {
                        let mut rng = Pcg32::new(pixel, s as u64);
                        let film = Vec2::new(x as f32 + rng.next_f32(), y as f32 + rng.next_f32());
                        let lens = concentric_disk(rng.next_f32(), rng.next_f32());
                        let (origin, dir) = view.ray(film.x, film.y, lens);
                        let l = tracer.radiance(origin, dir, &mut rng);
                        // A non-finite sample would poison the pixel; none is
                        // expected, but drop it rather than write NaN.
                        if l.is_finite() {
                            sum += l.as_dvec3();
                        }
                    }
                    if spp == 0 {
                        Vec3::ZERO
                    } else {
                        (sum / spp as f64).as_vec3()
                    }
                })
                .collect();
            if let Some(bar) = progress {
                bar.inc(1);
            }
            row
        })
        .collect();
    Image {
        width: w,
        height: h,
        pixels: rows.into_iter().flatten().collect(),
    }
}

/// One emitter as the light sampler sees it.
#[derive(Debug, Clone)]
enum Light {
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

struct Tracer<'a> {
    scene: &'a Scene,
    bvh: Bvh,
    lights: Vec<Light>,
    /// For each object, its index in `lights`, if it emits.
    light_of: Vec<Option<usize>>,
    /// Offset of spawned rays from the surface, scaled to the scene.
    eps: f32,
}

impl<'a> Tracer<'a> {
    fn new(scene: &'a Scene) -> Self {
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
        let (_, radius) = scene.bounding_sphere();
        Tracer {
            scene,
            bvh: Bvh::build(scene),
            lights,
            light_of,
            eps: crate::tolerance::PATH_OFFSET * radius.max(1e-3),
        }
    }

    /// Radiance arriving at `origin` from direction `-dir`.
    fn radiance(&self, origin: Vec3, dir: Vec3, rng: &mut Pcg32) -> Vec3 {
        let mut l = Vec3::ZERO;
        let mut beta = Vec3::ONE;
        let (mut origin, mut dir) = (origin, dir.normalize());
        // Density of the BSDF sample that produced `dir`; `None` after a
        // delta (mirror) bounce or for the camera ray, where emitters count fully.
        let mut bsdf_pdf: Option<f32> = None;
        for depth in 0.. {
            let Some(hit) = self.bvh.intersect(origin, dir, f32::INFINITY) else {
                if let Some(env) = &self.scene.lights.environment {
                    let weight = match bsdf_pdf {
                        None => 1.0,
                        Some(pb) => power_heuristic(pb, env.pdf(dir)),
                    };
                    l += beta * env.radiance(dir) * weight;
                }
                break;
            };
            let object = &self.scene.objects[hit.object as usize];
            let material = &self.scene.material_at(hit.object, hit.primitive, hit.point);
            let wo = -dir;
            let front = wo.dot(hit.geometric_normal) > 0.0;
            if material.is_emitter() && (front || object.two_sided) {
                let weight = match bsdf_pdf {
                    None => 1.0,
                    Some(pb) => {
                        let pl = self.light_pdf(origin, &hit);
                        power_heuristic(pb, pl)
                    }
                };
                l += beta * material.emission * weight;
            }
            if !front && !object.two_sided {
                break; // one-sided: the back absorbs
            }
            let (ng, ns) = if front {
                (hit.geometric_normal, hit.shading_normal)
            } else {
                (-hit.geometric_normal, -hit.shading_normal)
            };
            if let Some(glass) = material.glass() {
                // A delta bounce, so emitters met next count fully.
                let (next, weight, side) =
                    glass_bounce(material.ks, glass, wo, (ng, ns), front, rng);
                beta *= weight;
                bsdf_pdf = None;
                origin = hit.point + side * self.eps;
                dir = next;
                if !survives(&mut beta, depth, rng) {
                    break;
                }
                continue;
            }
            let bsdf = Bsdf::new(material, ns, wo);
            if bsdf.is_black() {
                break;
            }
            let spawn = hit.point + ng * self.eps;

            // Next-event estimation through the non-delta lobes.
            if bsdf.has_smooth_part() && !self.lights.is_empty() {
                l += self.emitter_sample(beta, &bsdf, spawn, (ng, ns), rng);
            }

            if bsdf.has_smooth_part() {
                l += beta * self.other_lights(&bsdf, spawn, (ng, ns), rng);
            }

            // Continue the path by sampling the BSDF.
            let Some(sample) = bsdf.sample(rng) else {
                break;
            };
            if sample.dir.dot(ng) <= 0.0 {
                break; // below the geometric surface
            }
            beta *= sample.weight;
            bsdf_pdf = sample.pdf;
            origin = spawn;
            dir = sample.dir;

            if !survives(&mut beta, depth, rng) {
                break;
            }
        }
        l
    }

    /// Next-event estimation of one emitting surface at `spawn` (geometric
    /// and shading normals `ng`, `ns`) for a path of throughput `beta`: a
    /// point on one emitter, weighted against the BSDF's sampling by the
    /// power heuristic (zero where it is blocked or below the surface).
    fn emitter_sample(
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
    fn other_lights(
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
    fn light_pdf(&self, x: Vec3, hit: &Hit) -> f32 {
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

fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// A sampled continuation of a path.
struct BsdfSample {
    dir: Vec3,
    /// `f * cos / pdf`, or `ks / p` for the mirror.
    weight: Vec3,
    /// Solid-angle density of the smooth lobes; `None` for the mirror.
    pdf: Option<f32>,
}

/// The vlf material at one shading point, facing `wo`.
struct Bsdf {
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
    fn new(m: &Material, n: Vec3, wo: Vec3) -> Bsdf {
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
    fn is_black(&self) -> bool {
        (self.kd + self.ks).max_element() <= 0.0 || self.cos_o <= 0.0
    }

    fn glossy(&self) -> bool {
        self.alpha > 0.0 && self.ks.max_element() > 0.0
    }

    /// Whether some lobe is not a delta (so light sampling can help).
    fn has_smooth_part(&self) -> bool {
        self.kd.max_element() > 0.0 || self.glossy()
    }

    /// The smooth lobes' BSDF value (without the cosine) for incident `wi`.
    fn eval(&self, wi: Vec3) -> Vec3 {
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
    fn pdf(&self, wi: Vec3) -> f32 {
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

    fn sample(&self, rng: &mut Pcg32) -> Option<BsdfSample> {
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

/// PCG32 (O'Neill's `pcg32_random_r`): small, fast and fully reproducible.
struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    const MULT: u64 = 6364136223846793005;

    /// A stream for sample `sample` of pixel `pixel`.
    fn new(pixel: u64, sample: u64) -> Pcg32 {
        let mut rng = Pcg32 {
            state: 0,
            inc: (splitmix64(pixel) << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(splitmix64(sample ^ (pixel << 32)));
        rng.next_u32();
        rng
    }

    fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }

    /// Uniform in [0, 1).
    fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
    }
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pcg32_matches_the_reference_sequence() {
        // pcg32_srandom_r(42, 54) from the PCG paper's demo program.
        let mut rng = Pcg32 {
            state: 0,
            inc: (54 << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(42);
        rng.next_u32();
        let got: Vec<u32> = (0..3).map(|_| rng.next_u32()).collect();
        assert_eq!(got, [0xa15c02b7, 0x7b47f409, 0xba1d3330]);
    }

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
