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

mod bsdf;
mod lights;
mod path;
mod rng;

use crate::field::bvh::Bvh;
use crate::image::Image;
use crate::sampling::concentric_disk;
use crate::scene::{Scene, View};
use glam::{DVec3, Vec2, Vec3};
use lights::Light;
use rayon::prelude::*;
use rng::Pcg32;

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

/// The path tracer of one scene: its ray caster and its emitters.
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
    /// The tracer of `scene`: its BVH, its emitters and the ray offset.
    fn new(scene: &'a Scene) -> Self {
        let (lights, light_of) = lights::emitters(scene);
        let (_, radius) = scene.bounding_sphere();
        Tracer {
            scene,
            bvh: Bvh::build(scene),
            lights,
            light_of,
            eps: crate::tolerance::PATH_OFFSET * radius.max(1e-3),
        }
    }
}
