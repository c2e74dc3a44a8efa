//! The smooth transport's gather: each diffuse element collects the unshot
//! radiance arriving along every direction of the set through its point.

use super::direct::{
    is_flat_mirror, lights_direct, mirror_samples, sampled_direct_shared, sampled_flat_mirrors,
    sampled_mirrored, FirstBounce, MIRROR_PAIRS,
};
use super::share::Share;
use super::specular::specular_pull;
use super::statics::unshot_out_but;
use super::{
    caustics, exact, share, DirectLighting, NextCycle, PropagationParams, SceneRays, Transport,
    Unshot, GATHER_STEPS,
};
use crate::field::directions::Oriented;
use crate::field::specular::Slots;
use crate::field::{FieldGeometry, SAME};
use crate::tolerance::depth_tolerance;
use glam::Vec3;
use rayon::prelude::*;

/// Whether the partner `p` of `t` faces back towards `t` (light arrives at its front).
#[inline]
pub(super) fn faces_back(sub: &crate::field::Subfield, t: usize, p: usize) -> bool {
    (sub.prim(t) & SAME) != (sub.prim(p) & SAME)
}

/// The radiance arriving at point `x` on primitive side `prim` travelling
/// against oriented direction `towards_source` (i.e. coming from there), read
/// from the nearest ray of that direction, less the specular light of the
/// primitives `no_specular` marks (by primitive; empty for none). `None` if
/// the field has no T-intersection of this surface there.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn arriving(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    o: Oriented,
    x: Vec3,
    prim: u32,
    tolerance: f32,
    no_specular: &[bool],
) -> Option<Vec3> {
    arriving_source(geo, o, x, prim, tolerance).map(|source| {
        source.map_or(Vec3::ZERO, |(k, p)| {
            unshot_out_but(geo, slots, unshot, k, p, no_specular)
        })
    })
}

/// Where the light of [`arriving`] comes from: `None` if the field has no
/// T-intersection of this surface there, `Some(None)` if nothing sends light
/// (it leaves the scene or meets a back face), else the subfield and index of
/// the T-intersection that sends it.
#[inline]
pub(super) fn arriving_source(
    geo: &FieldGeometry,
    o: Oriented,
    x: Vec3,
    prim: u32,
    tolerance: f32,
) -> Option<Option<(usize, usize)>> {
    let k = o.index as usize;
    // One projection gives the nearest ray and the depth along it.
    let f = geo.grid.to_frame(geo.directions.get(k), x);
    let (i, j) = (
        crate::field::floor_i32(geo.grid.cell_coord(f.x)),
        crate::field::floor_i32(geo.grid.cell_coord(f.y)),
    );
    let sub = &geo.subfields[k];
    let range = sub.ray(i, j)?;
    let t = geo.tint_at_depth(sub, range.clone(), f.z, prim, tolerance)?;
    // The surface must send light towards the source, i.e. along `o`.
    if sub.along_w(t) == o.flipped {
        return None;
    }
    Some(match sub.partner(t, &range) {
        Some(p) if faces_back(sub, t, p) && sends_along_ray(geo, k, (i, j), p) => Some((k, p)),
        _ => None,
    })
}

/// Whether T-intersection `t` of ray `cell` in subfield `k` sends light the
/// way it leaves along that ray: as in Mitsuba, a smooth mesh's triangle
/// sends nothing towards directions below its shading normal's hemisphere,
/// though they lie above its face (a box of shared vertices near its edges).
#[inline]
pub(super) fn sends_along_ray(geo: &FieldGeometry, k: usize, cell: (i32, i32), t: usize) -> bool {
    let prim = &geo.primitives[geo.subfields[k].primitive(t) as usize];
    if !matches!(
        prim.kind,
        crate::field::primitive::PrimKind::Triangle { .. }
    ) {
        return true;
    }
    let x = geo.tint_point(k, cell.0, cell.1, t);
    prim.shading_normal(x).dot(geo.leaving(k, t)) > 0.0
}

#[allow(clippy::too_many_arguments)] // the cycle's inputs and the processes sharing it
pub(super) fn gather_smooth(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    unshot: &Unshot,
    rays: &dyn SceneRays,
    next: NextCycle,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> Unshot {
    let cycle = next.number;
    let elements = &geo.elements;
    let count = elements.len();
    let first = unshot.emission;
    let sampled = first && params.direct == DirectLighting::Sampled;
    // In the sampled first bounce the only unshot light is the emission, which
    // the diffuse receivers see through the emitter samples instead; the field
    // still carries it for the specular pull.
    let gather_field = !sampled;
    let (stride, phase) = late_stride(params, cycle);
    let receives: Vec<bool> = (0..count)
        .map(|e| geo.material_of(elements.prim[e]).kd != Vec3::ZERO)
        .collect();
    // Each element's face normal, where its shading normal differs.
    let faces: Vec<Option<Vec3>> = (0..count)
        .map(|e| {
            let face = geo.normal_at(elements.prim[e], elements.position[e]);
            (face != elements.normal[e]).then_some(face)
        })
        .collect();
    let (flat_mirrors, curved_mirrors) = sampled_specular(geo, unshot);
    let no_specular: Vec<bool> = flat_mirrors
        .iter()
        .zip(&curved_mirrors)
        .map(|(&f, &c)| f || c)
        .collect();
    let mut irradiance = if gather_field {
        let reads = GatherReads {
            receives: &receives,
            faces: &faces,
            no_specular: &no_specular,
            stride,
            phase,
        };
        gather_through_field(geo, slots, unshot, reads, progress, share)
    } else {
        progress(GATHER_STEPS);
        vec![Vec3::ZERO; count]
    };
    let delivered = add_first_bounce(
        geo,
        params,
        rays,
        share,
        unshot,
        (&flat_mirrors, &curved_mirrors),
        &mut irradiance,
    );
    let (specular, remote) = specular_pull(
        geo,
        params,
        slots,
        unshot,
        sampled.then_some(rays),
        next.spare,
        progress,
        share,
    );
    Unshot {
        irradiance,
        specular,
        emission: false,
        mirrored_emission: sampled,
        delivered,
        statics: unshot.statics.clone(),
        remote,
    }
}

/// Which directions a gather of `cycle` reads: every `stride`-th from
/// `phase` on. Light that has already bounced twice is smooth: from the
/// third gather on, every `stride`-th direction is read and the rest are
/// filled with their mean (the gather's normalisation), a quarter of the
/// work; from the fifth (under a tenth of the emitted power left) every
/// second of those. The subset read turns with the cycle, so successive
/// cycles read different directions and their errors average out instead
/// of adding.
fn late_stride(params: &PropagationParams, cycle: u32) -> (usize, usize) {
    let stride = match (params.transport, cycle) {
        (Transport::Smooth, 3 | 4) => params.late_stride.max(1),
        (Transport::Smooth, 5..) => 2 * params.late_stride.max(1),
        _ => 1,
    };
    (stride, cycle as usize % stride)
}

/// The mirrors whose first reflection of the emission a gather takes by
/// sampling instead of through the field, by primitive: flat ones and
/// curved ones (with glass). Both are empty after the emission's first
/// reflection.
///
/// The emission's first reflection in flat mirrors is an image of each
/// emitter behind the mirror: small facets show it through a few direction
/// cells each, a lattice of bright patches on the receivers (one per cell),
/// so it is sampled as direct light instead. Curved mirrors show an emitter
/// through a few direction cells, which the elements' one line per
/// direction turns into a lattice of dots: their light is traced from the
/// emitters instead (caustics), as is the light glass passes (the field
/// leaves the emission at glass out).
fn sampled_specular(geo: &FieldGeometry, unshot: &Unshot) -> (Vec<bool>, Vec<bool>) {
    if !unshot.mirrored_emission {
        return (Vec::new(), Vec::new());
    }
    (
        sampled_flat_mirrors(geo, MIRROR_PAIRS),
        caustics::casters(geo, |p| is_flat_mirror(geo, p)),
    )
}

/// Adds to `irradiance` (per element) what a gather takes by sampling
/// rather than through the field: in the first bounce, the emitting
/// surfaces' direct light (when sampled) and the lights that are no
/// surface; after it, the emitters' images in the flat mirrors and the
/// caustics of the curved ones (`mirrors`, by primitive, empty for none).
/// The power the lights that are no surface delivered.
#[allow(clippy::too_many_arguments)] // the cycle's inputs and the processes sharing it
pub(super) fn add_first_bounce(
    geo: &FieldGeometry,
    params: &PropagationParams,
    rays: &dyn SceneRays,
    share: &dyn Share,
    unshot: &Unshot,
    (flat_mirrors, curved_mirrors): (&[bool], &[bool]),
    irradiance: &mut [Vec3],
) -> Vec3 {
    let first = unshot.emission;
    if first && params.direct == DirectLighting::Sampled {
        let bounce = FirstBounce {
            surfaces: true,
            lights: false,
        };
        let direct = sampled_direct_shared(geo, params.direct_samples, rays, share, bounce);
        for (e, d) in irradiance.iter_mut().zip(direct) {
            *e += d;
        }
    }
    // The lights that are no surface reach the receivers only by sampling,
    // whatever the first bounce of the emitting surfaces.
    let delivered = if first {
        lights_direct(geo, params, rays, share, &unshot.statics, irradiance)
    } else {
        Vec3::ZERO
    };
    if flat_mirrors.iter().any(|&m| m) {
        let mirrored = sampled_mirrored(geo, mirror_samples(params), rays, flat_mirrors);
        for (e, d) in irradiance.iter_mut().zip(mirrored) {
            *e += d;
        }
    }
    if curved_mirrors.iter().any(|&m| m) {
        let caustic = caustics::caustic_irradiance(geo, rays, curved_mirrors);
        for (e, d) in irradiance.iter_mut().zip(caustic) {
            *e += d;
        }
    }
    delivered
}

/// What a cycle's gather through the field reads besides the field: per
/// element whether it receives light and its face normal where its shading
/// normal differs, the primitives whose specular light is left out (by
/// primitive), and the directions read (every `stride`-th from `phase`).
pub(super) struct GatherReads<'a> {
    pub(super) receives: &'a [bool],
    pub(super) faces: &'a [Option<Vec3>],
    pub(super) no_specular: &'a [bool],
    pub(super) stride: usize,
    pub(super) phase: usize,
}

/// The irradiance each element gathers of the unshot light arriving along
/// the field's rays of every direction `reads` names, the directions
/// shared between the processes of `share` (each its own subfields' in a
/// partitioned build); directions not read (the stride) or whose ray misses
/// the element's surface near it are filled with the mean of the others.
/// The sums are exact ([`super::exact`]), so they do not depend on how the
/// directions are split between processes or threads.
pub(super) fn gather_through_field(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    reads: GatherReads,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> Vec<Vec3> {
    let count = geo.elements.len();
    let read: Vec<usize> = (0..geo.directions.len())
        .filter(|k| k % reads.stride == reads.phase)
        .collect();
    // This process's directions: its own subfields' where it holds only
    // those, else an equal share of those read.
    let mine: Vec<usize> = match &geo.partition {
        Some(part) => read.into_iter().filter(|&k| part.holds(k)).collect(),
        None => {
            let owner = share::split_by_weight(&vec![1; read.len()], share.ranks());
            read.into_iter()
                .zip(owner)
                .filter(|&(_, o)| o == share.rank())
                .map(|(k, _)| k)
                .collect()
        }
    };
    // Per element: the three channels' sums and the weight found.
    let mut sums = vec![[0i128; 4]; count];
    // Few blocks, large ones: each block reads every subfield, and a long
    // run of elements reads each in long runs of its rays.
    let block = count
        .div_ceil(BLOCKS_PER_THREAD * rayon::current_num_threads())
        .max(MIN_ELEMENT_BLOCK);
    let blocks = count.div_ceil(block).max(1);
    let done = std::sync::atomic::AtomicUsize::new(0);
    sums.par_chunks_mut(block)
        .enumerate()
        .for_each(|(b, sums)| {
            gather_block(geo, slots, unshot, &reads, &mine, b * block, sums);
            // GATHER_STEPS ticks over the blocks.
            let before = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let ticks = |d: usize| (d * GATHER_STEPS as usize / blocks) as u64;
            progress(ticks(before + 1) - ticks(before));
        });
    if count == 0 {
        progress(GATHER_STEPS);
    }
    let totals = exact::totals_across(share, bytemuck::cast_slice(&sums));
    drop(sums);
    // Directions not read (the stride) or whose ray misses this surface
    // near the point (edges, grazing) are filled with the mean of the others.
    let hemisphere = &unshot.statics.hemisphere;
    totals
        .chunks_exact(4)
        .zip(hemisphere)
        .map(|(t, &hemisphere)| {
            if t[3] > 0.0 {
                Vec3::new(t[0], t[1], t[2]) * (hemisphere / t[3])
            } else {
                Vec3::ZERO
            }
        })
        .collect()
}

/// Blocks of elements per thread in the gather (a block takes all its
/// directions, one after another, for its elements; neighbouring elements
/// read neighbouring rays of each subfield). Any split gives the same sums.
const BLOCKS_PER_THREAD: usize = 2;
/// The fewest elements in a block of the gather.
const MIN_ELEMENT_BLOCK: usize = 1024;

/// [`gather_through_field`] for the elements from `first` on that `sums`
/// holds: each one's exact sums of the light arriving along `directions`
/// (three channels) and of the weight found.
fn gather_block(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    reads: &GatherReads,
    directions: &[usize],
    first: usize,
    sums: &mut [[i128; 4]],
) {
    let elements = &geo.elements;
    let h = geo.grid.h;
    for &k in directions {
        let dir = geo.directions.get(k);
        for (i, sum) in sums.iter_mut().enumerate() {
            let e = first + i;
            if !reads.receives[e] {
                continue;
            }
            let cos = elements.normal[e].dot(dir.w);
            if cos.abs() < 0.02 {
                continue;
            }
            let weight = cos.abs() * dir.weight;
            // Light arrives from the side the normal faces; as in
            // Mitsuba, none from below the face, though the shading
            // normal's hemisphere takes in that direction (a smooth
            // mesh's face would have to let it through).
            if reads.faces[e].is_some_and(|face| face.dot(dir.w) * cos <= 0.0) {
                sum[3] += exact::to_fixed(weight);
                continue;
            }
            let o = Oriented {
                index: k as u32,
                flipped: cos < 0.0,
            };
            let tol = depth_tolerance(h, cos);
            if let Some(l) = arriving(
                geo,
                slots,
                unshot,
                o,
                elements.position[e],
                elements.prim[e],
                tol,
                reads.no_specular,
            ) {
                let l = l * weight;
                sum[0] += exact::to_fixed(l.x);
                sum[1] += exact::to_fixed(l.y);
                sum[2] += exact::to_fixed(l.z);
                sum[3] += exact::to_fixed(weight);
            }
        }
    }
}
