//! Caustics: the emitters' light reflected once by curved ideal mirrors
//! (spheres and smooth-shaded meshes) onto diffuse surfaces, traced from
//! the emitters and splatted onto the elements around where it lands.
//!
//! Read through the field, a curved mirror shows an emitter through a few
//! direction cells, and a diffuse element reads each direction once
//! through its own point: whether a direction's line meets the emitter's
//! small image in the mirror depends on how the element sits between the
//! lines, so the reflected light lands as a lattice of dots. Traced from
//! the emitter instead, each photon carries a known power to where the
//! mirror sends it, and a kernel a few cells wide turns the photons into
//! smooth irradiance.

use super::SceneRays;
use crate::field::FieldGeometry;
use crate::sampling::{hash, sample_2d};
use glam::Vec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// Photons traced per emitter and curved mirror object.
pub const PHOTONS_PER_PAIR: u32 = 1 << 19;

/// Radius of the splatting kernel, in cells of the field's grid.
const KERNEL_CELLS: f32 = 4.0;

/// Photons are traced in this many fixed batches, each summed on its own
/// and the batches in order: the same sums on any number of threads.
const BATCHES: usize = 16;

/// The primitives that are curved ideal mirrors: specular, neither glossy
/// nor emitting, and not flat (`flat` says which are, by primitive).
pub fn curved_mirrors(geo: &FieldGeometry, flat: impl Fn(usize) -> bool) -> Vec<bool> {
    (0..geo.primitives.len())
        .map(|p| {
            let m = geo.material_of(p as u32);
            m.is_specular() && !m.is_glossy() && !m.is_emitter() && !flat(p)
        })
        .collect()
}

/// A primitive sampled uniformly by area.
struct AreaSampler {
    prims: Vec<usize>,
    /// Cumulative areas, the last the total.
    cumulative: Vec<f32>,
}

impl AreaSampler {
    fn new(geo: &FieldGeometry, prims: Vec<usize>) -> Self {
        let mut total = 0.0;
        let cumulative = prims
            .iter()
            .map(|&p| {
                total += geo.primitives[p].area();
                total
            })
            .collect();
        AreaSampler { prims, cumulative }
    }

    fn area(&self) -> f32 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// The primitive holding `u` of the total area, and `u` rescaled
    /// within it.
    fn pick(&self, u: f32) -> (usize, f32) {
        let target = u * self.area();
        let i = self
            .cumulative
            .partition_point(|&c| c <= target)
            .min(self.prims.len() - 1);
        let below = if i == 0 { 0.0 } else { self.cumulative[i - 1] };
        let width = (self.cumulative[i] - below).max(f32::MIN_POSITIVE);
        (
            self.prims[i],
            ((target - below) / width).clamp(0.0, 1.0 - f32::EPSILON),
        )
    }
}

/// The elements by the cube of space (of the kernel's size) they lie in.
struct ElementGrid {
    cell: f32,
    cubes: HashMap<(i32, i32, i32), Vec<u32>>,
}

impl ElementGrid {
    fn new(geo: &FieldGeometry, receives: &[bool], cell: f32) -> Self {
        let mut cubes: HashMap<(i32, i32, i32), Vec<u32>> = HashMap::new();
        for (e, &p) in geo.elements.position.iter().enumerate() {
            if receives[e] {
                cubes.entry(Self::key(p, cell)).or_default().push(e as u32);
            }
        }
        ElementGrid { cell, cubes }
    }

    fn key(p: Vec3, cell: f32) -> (i32, i32, i32) {
        let q = (p / cell).floor();
        (q.x as i32, q.y as i32, q.z as i32)
    }

    /// The elements within one cube of `p`'s.
    fn around(&self, p: Vec3) -> impl Iterator<Item = u32> + '_ {
        let (x, y, z) = Self::key(p, self.cell);
        (-1..=1)
            .flat_map(move |a| (-1..=1).flat_map(move |b| (-1..=1).map(move |c| (a, b, c))))
            .filter_map(move |(a, b, c)| self.cubes.get(&(x + a, y + b, z + c)))
            .flatten()
            .copied()
    }
}

/// One photon's path: where it lands, on which surface, with what power
/// (already reflected by the mirror), or `None` where it is lost.
struct Landing {
    point: Vec3,
    surface: u32,
    normal: Vec3,
    power: Vec3,
}

/// Irradiance at every element from the emitters' light reflected once by
/// the curved mirrors (`curved`, by primitive), traced from the emitters:
/// [`PHOTONS_PER_PAIR`] photons per emitter and mirror object, each from a
/// point on the emitter to a point on the mirror (both uniform by area),
/// reflected about the mirror's shading normal and splatted with a kernel
/// [`KERNEL_CELLS`] cells wide onto the elements of the surface it lands on.
pub fn caustic_irradiance(geo: &FieldGeometry, rays: &dyn SceneRays, curved: &[bool]) -> Vec<Vec3> {
    let count = geo.elements.len();
    let emitters: Vec<usize> = (0..geo.primitives.len())
        .filter(|&p| geo.material_of(p as u32).is_emitter())
        .collect();
    // Mirrors by object, so a mesh is one sampler.
    let mut by_object: Vec<(u32, Vec<usize>)> = Vec::new();
    for p in (0..geo.primitives.len()).filter(|&p| curved.get(p).is_some_and(|&c| c)) {
        let object = geo.primitives[p].object;
        match by_object.iter_mut().find(|(o, _)| *o == object) {
            Some((_, list)) => list.push(p),
            None => by_object.push((object, vec![p])),
        }
    }
    if emitters.is_empty() || by_object.is_empty() || count == 0 {
        return vec![Vec3::ZERO; count];
    }
    let receives: Vec<bool> = (0..count)
        .map(|e| geo.material_of(geo.elements.prim[e]).kd != Vec3::ZERO)
        .collect();
    let mut two_sided = vec![false; geo.materials.len()];
    for p in geo.primitives.iter().filter(|p| p.flipped) {
        two_sided[p.object as usize] = true;
    }
    let radius = KERNEL_CELLS * geo.grid.h;
    let grid = ElementGrid::new(geo, &receives, radius);
    let h2 = geo.grid.h * geo.grid.h;
    // The area each element stands for: its cell's footprint on the surface.
    let element_area: Vec<f32> = (0..count)
        .map(|e| {
            let ng = geo.normal_at(geo.elements.prim[e], geo.elements.position[e]);
            let w = geo.directions.get(geo.elements.subfield[e] as usize).w;
            h2 / ng.dot(w).abs().max(0.05)
        })
        .collect();
    let mut total = vec![Vec3::ZERO; count];
    for (pair, (&emitter, (_, mirror))) in emitters
        .iter()
        .flat_map(|e| by_object.iter().map(move |m| (e, m)))
        .enumerate()
    {
        let mirrors = AreaSampler::new(geo, mirror.clone());
        let per_batch = PHOTONS_PER_PAIR.div_ceil(BATCHES as u32);
        let partial: Vec<Vec<Vec3>> = (0..BATCHES)
            .into_par_iter()
            .map(|batch| {
                let mut sums = vec![Vec3::ZERO; count];
                for i in 0..per_batch {
                    let index = batch as u32 * per_batch + i;
                    if index >= PHOTONS_PER_PAIR {
                        break;
                    }
                    let seed = hash(pair as u32 ^ hash(index));
                    let Some(landing) =
                        trace(geo, rays, &two_sided, emitter, &mirrors, index, seed)
                    else {
                        continue;
                    };
                    splat(geo, &grid, &element_area, radius, &landing, &mut sums);
                }
                sums
            })
            .collect();
        for sums in &partial {
            for (t, s) in total.iter_mut().zip(sums) {
                *t += *s;
            }
        }
    }
    total
}

/// Photon `index` from `emitter` by way of one of `mirrors`.
fn trace(
    geo: &FieldGeometry,
    rays: &dyn SceneRays,
    two_sided: &[bool],
    emitter: usize,
    mirrors: &AreaSampler,
    index: u32,
    seed: u32,
) -> Option<Landing> {
    let eps = 1e-4 * geo.grid.radius;
    let source = &geo.primitives[emitter];
    let (u, v) = sample_2d(index, PHOTONS_PER_PAIR, seed);
    let (a, b) = sample_2d(index, PHOTONS_PER_PAIR, hash(seed ^ 0x68e3_1da4));
    let (m, a) = mirrors.pick(a);
    let mirror = &geo.primitives[m];
    let y = source.point_on(u, v);
    let z = mirror.point_on(a, b);
    let to_mirror = z - y;
    let dist2 = to_mirror.length_squared();
    let dist = dist2.sqrt();
    let w = to_mirror / dist;
    let (n_source, n_mirror) = (source.geometric_normal(y), mirror.geometric_normal(z));
    let (cos_source, cos_mirror) = (n_source.dot(w), -n_mirror.dot(w));
    if cos_source <= 0.0 || cos_mirror <= 0.0 {
        return None;
    }
    // The shading normal reflects, and must face the incoming light too.
    let n = mirror.shading_normal(z);
    if -n.dot(w) <= 0.0 {
        return None;
    }
    let reflected = w + 2.0 * (-n.dot(w)) * n;
    if reflected.dot(n_mirror) <= 0.0 {
        return None;
    }
    if rays.occluded(y + n_source * eps, w, dist - 2.0 * eps) {
        return None;
    }
    let material = geo.material_at(m as u32, z);
    let le = geo.material_of(emitter as u32).emission;
    let power = le
        * material.specular_at(cos_mirror)
        * (cos_source * cos_mirror / dist2 * source.area() * mirrors.area()
            / PHOTONS_PER_PAIR as f32);
    let (object, point, normal) = rays.first_surface(z + n_mirror * eps, reflected)?;
    // One-sided surfaces receive on their front only; a two-sided one on
    // the side the photon arrives at (its flipped copy's surface).
    let front = normal.dot(reflected) < 0.0;
    if !front && !two_sided.get(object as usize).is_some_and(|&t| t) {
        return None;
    }
    Some(Landing {
        point,
        surface: (object << 1) | (!front) as u32,
        normal: if front { normal } else { -normal },
        power,
    })
}

/// Adds `landing`'s power to the elements of its surface within `radius`
/// of it, weighted by an Epanechnikov kernel normalised over the elements
/// found, each divided by the area it stands for.
fn splat(
    geo: &FieldGeometry,
    grid: &ElementGrid,
    element_area: &[f32],
    radius: f32,
    landing: &Landing,
    sums: &mut [Vec3],
) {
    let r2 = radius * radius;
    let mut found: [(u32, f32); 128] = [(0, 0.0); 128];
    let mut len = 0;
    let mut weight_sum = 0.0;
    let mut consider = |e: u32| {
        let p = geo.elements.position[e as usize];
        let prim = geo.elements.prim[e as usize];
        if geo.surfaces[prim as usize] != landing.surface {
            return;
        }
        let offset = p - landing.point;
        let d2 = offset.length_squared();
        // On the surface where it landed: near its tangent plane, facing as it.
        if d2 >= r2
            || offset.dot(landing.normal).abs() > 0.5 * radius
            || geo.elements.normal[e as usize].dot(landing.normal) <= 0.5
        {
            return;
        }
        let w = 1.0 - d2 / r2;
        if len < found.len() {
            found[len] = (e, w);
            len += 1;
            weight_sum += w;
        }
    };
    for e in grid.around(landing.point) {
        consider(e);
    }
    if weight_sum <= 0.0 {
        return;
    }
    for &(e, w) in &found[..len] {
        sums[e as usize] += landing.power * (w / weight_sum / element_area[e as usize]);
    }
}
