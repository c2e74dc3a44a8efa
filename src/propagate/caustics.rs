//! Caustics: the emitters' light reflected once by curved ideal mirrors
//! (spheres and smooth-shaded meshes), or passed through glass (refracted
//! and reflected any number of times), onto diffuse surfaces, traced from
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

/// The primitives whose caustics are traced: curved ideal mirrors
/// (specular, neither glossy nor emitting nor glass, and not flat: `flat`
/// says which are, by primitive) and glass.
pub fn casters(geo: &FieldGeometry, flat: impl Fn(usize) -> bool) -> Vec<bool> {
    (0..geo.primitives.len())
        .map(|p| {
            let m = geo.material_of(p as u32);
            let mirror = m.is_specular() && !m.is_glossy() && m.glass().is_none() && !flat(p);
            !m.is_emitter() && (mirror || m.glass().is_some())
        })
        .collect()
}

/// Interfaces a photon crosses or is reflected by after the first before
/// it is dropped (light caught inside glass by total internal reflection).
const MAX_INTERACTIONS: u32 = 24;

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
        let glass = geo.material_of(mirror[0] as u32).glass().is_some();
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
                    let Some(landing) = (match glass {
                        true => trace_glass(geo, rays, &two_sided, emitter, &mirrors, index, seed),
                        false => trace(geo, rays, &two_sided, emitter, &mirrors, index, seed),
                    }) else {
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

/// A photon's first leg: from a point of an emitter to a point of one of
/// the targets, both uniform by area, the target's side facing the
/// emitter and nothing between them.
struct Leg {
    /// The target primitive met.
    target: usize,
    /// Where on it.
    point: Vec3,
    /// The photon's direction.
    dir: Vec3,
    /// The target side's geometric normal there, and its cosine to `-dir`.
    normal: Vec3,
    cos_target: f32,
    /// The emitter's radiance and the factor that makes it the photon's
    /// power: `cos_source cos_target / d^2 * A_source * A_targets / N`.
    emission: Vec3,
    scale: f32,
}

/// Photon `index`'s first leg from `emitter` to one of `targets`.
fn first_leg(
    geo: &FieldGeometry,
    rays: &dyn SceneRays,
    emitter: usize,
    targets: &AreaSampler,
    index: u32,
    seed: u32,
) -> Option<Leg> {
    let eps = crate::tolerance::surface_offset(geo.grid.radius);
    let source = &geo.primitives[emitter];
    let (u, v) = sample_2d(index, PHOTONS_PER_PAIR, seed);
    let (a, b) = sample_2d(index, PHOTONS_PER_PAIR, hash(seed ^ 0x68e3_1da4));
    let (m, a) = targets.pick(a);
    let target = &geo.primitives[m];
    let y = source.point_on(u, v);
    let z = target.point_on(a, b);
    let to_target = z - y;
    let dist2 = to_target.length_squared();
    let dist = dist2.sqrt();
    let w = to_target / dist;
    let (n_source, n_target) = (source.geometric_normal(y), target.geometric_normal(z));
    let (cos_source, cos_target) = (n_source.dot(w), -n_target.dot(w));
    if cos_source <= 0.0 || cos_target <= 0.0 {
        return None;
    }
    if rays.occluded(y + n_source * eps, w, dist - 2.0 * eps) {
        return None;
    }
    Some(Leg {
        target: m,
        point: z,
        dir: w,
        normal: n_target,
        cos_target,
        emission: geo.material_of(emitter as u32).emission,
        scale: cos_source * cos_target / dist2 * source.area() * targets.area()
            / PHOTONS_PER_PAIR as f32,
    })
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
    let leg = first_leg(geo, rays, emitter, mirrors, index, seed)?;
    let (m, z, w) = (leg.target, leg.point, leg.dir);
    // The shading normal reflects, and must face the incoming light too.
    let n = geo.primitives[m].shading_normal(z);
    if -n.dot(w) <= 0.0 {
        return None;
    }
    let reflected = w + 2.0 * (-n.dot(w)) * n;
    if reflected.dot(leg.normal) <= 0.0 {
        return None;
    }
    let material = geo.material_at(m as u32, z);
    let power = leg.emission * material.specular_at(leg.cos_target) * leg.scale;
    let eps = crate::tolerance::surface_offset(geo.grid.radius);
    let (object, point, normal) = rays.first_surface(z + leg.normal * eps, reflected)?;
    land(two_sided, (object, point, normal), reflected, power)
}

/// Where a photon travelling along `dir` with `power` that meets the
/// surface `(object, point, front normal)` lands: one-sided surfaces
/// receive on their front only, a two-sided one on the side the photon
/// arrives at (its flipped copy's surface).
fn land(
    two_sided: &[bool],
    (object, point, normal): (u32, Vec3, Vec3),
    dir: Vec3,
    power: Vec3,
) -> Option<Landing> {
    let front = normal.dot(dir) < 0.0;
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

/// A number in `[0, 1)` from a hash.
fn unit(h: u32) -> f32 {
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Photon `index` from `emitter` to a point of one of the glass primitives
/// `targets` (both uniform by area) that the emitter sees unblocked, then
/// on through the glass: at each interface reflected with the Fresnel
/// probability (times `ks`) or else transmitted (times `kt`; refracted by
/// Snell's law, or straight on through a thin pane), and off ideal mirrors,
/// until it meets another surface. A photon that only went straight
/// through thin panes is dropped: the shadow rays of the direct light
/// carry that light already.
fn trace_glass(
    geo: &FieldGeometry,
    rays: &dyn SceneRays,
    two_sided: &[bool],
    emitter: usize,
    targets: &AreaSampler,
    index: u32,
    seed: u32,
) -> Option<Landing> {
    let leg = first_leg(geo, rays, emitter, targets, index, seed)?;
    let eps = crate::tolerance::surface_offset(geo.grid.radius);
    let (m, mut z, mut dir) = (leg.target, leg.point, leg.dir);
    let mut power = leg.emission * leg.scale;
    let mut material = *geo.material_of(m as u32);
    // The front normal of the object met (the target's side may be its
    // flipped copy), and whether the photon has been bent (reflected, or
    // refracted by a solid).
    let mut front = if geo.primitives[m].flipped {
        -leg.normal
    } else {
        leg.normal
    };
    let mut bent = false;
    for step in 0..MAX_INTERACTIONS {
        let inside = front.dot(dir) > 0.0;
        let n = if inside { -front } else { front };
        let cos_i = -n.dot(dir);
        let reflect = match material.glass() {
            Some(glass) => {
                let f = glass.reflectance(cos_i, inside);
                // Where light leaving back along `-dir` would have come
                // from is where the photon goes on (paths reverse): Snell
                // into the other side, or straight through a pane; `None`
                // under total internal reflection.
                let through = glass.transmitted_share(-dir, n, inside);
                let u = unit(hash(seed ^ (step + 1).wrapping_mul(0x9e37_79b9)));
                match through {
                    Some((far, _)) if u >= f => {
                        power *= glass.kt;
                        bent |= !glass.thin;
                        dir = far;
                        false
                    }
                    _ => {
                        power *= material.ks;
                        true
                    }
                }
            }
            None => {
                power *= material.specular_at(cos_i);
                true
            }
        };
        let lift = if reflect {
            dir += 2.0 * cos_i * n;
            bent = true;
            n
        } else {
            -n
        };
        if power.max_element() <= 0.0 {
            return None;
        }
        let (object, point, normal) = rays.first_surface(z + lift * eps, dir)?;
        let next = geo.materials[object as usize];
        let onward = next.glass().is_some()
            || (next.is_specular() && !next.is_glossy() && next.kd == Vec3::ZERO);
        if !onward {
            return bent.then(|| land(two_sided, (object, point, normal), dir, power))?;
        }
        material = next;
        front = normal;
        z = point;
    }
    None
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
