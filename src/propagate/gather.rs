//! The smooth transport's gather: each diffuse element collects the unshot
//! radiance arriving along every direction of the set through its point.

use super::direct::{
    is_flat_mirror, lights_direct, mirror_samples, sampled_direct_shared, sampled_flat_mirrors,
    sampled_mirrored, FirstBounce, MIRROR_PAIRS,
};
use super::share::Share;
use super::specular::{complete_chunks, specular_pull};
use super::statics::unshot_out_but;
use super::{
    caustics, share, DirectLighting, NextCycle, PropagationParams, SceneRays, Transport, Unshot,
    CHUNKS,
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
        progress(CHUNKS as u64);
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
/// the field's rays of every direction `reads` names, its chunks of
/// directions shared between the processes of `share`; directions not read
/// (the stride) or whose ray misses the element's surface near it are
/// filled with the mean of the others.
pub(super) fn gather_through_field(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    reads: GatherReads,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> Vec<Vec3> {
    let count = geo.elements.len();
    let k_count = geo.directions.len();
    let chunk_len = k_count.div_ceil(CHUNKS);
    // Each chunk is gathered by one process, all of it, so its sums are
    // the one-process sums; the directions it reads are its work.
    let chunk_reads: Vec<u64> = (0..CHUNKS)
        .map(|c| {
            ((c * chunk_len)..((c + 1) * chunk_len).min(k_count))
                .filter(|k| k % reads.stride == reads.phase)
                .count() as u64
        })
        .collect();
    // (A partitioned build's chunks are gathered where their subfields are.)
    let chunk_owner = match &geo.partition {
        Some(part) => part.chunk_owner.clone(),
        None => share::split_by_weight(&chunk_reads, share.ranks()),
    };
    let rank = share.rank();
    let partial: Vec<(Vec<Vec3>, Vec<f32>)> = (0..CHUNKS)
        .into_par_iter()
        .map(|c| {
            if chunk_owner[c] != rank {
                progress(1);
                return (Vec::new(), Vec::new());
            }
            let directions = (c * chunk_len)..((c + 1) * chunk_len).min(k_count);
            let sums = gather_chunk(geo, slots, unshot, &reads, directions);
            progress(1);
            sums
        })
        .collect();
    let partial = complete_chunks(share, partial, count, &chunk_owner);
    let mut e_sum = vec![Vec3::ZERO; count];
    let mut found = vec![0.0f32; count];
    for (es, fs) in &partial {
        for e in 0..count {
            e_sum[e] += es[e];
            found[e] += fs[e];
        }
    }
    // Directions not read (the stride) or whose ray misses this surface
    // near the point (edges, grazing) are filled with the mean of the others.
    let hemisphere = &unshot.statics.hemisphere;
    (0..count)
        .map(|e| {
            if found[e] > 0.0 {
                e_sum[e] * (hemisphere[e] / found[e])
            } else {
                Vec3::ZERO
            }
        })
        .collect()
}

/// One chunk of [`gather_through_field`]: per element, the weighted sum of
/// the light arriving along `directions` and the weight found.
pub(super) fn gather_chunk(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    reads: &GatherReads,
    directions: std::ops::Range<usize>,
) -> (Vec<Vec3>, Vec<f32>) {
    let elements = &geo.elements;
    let count = elements.len();
    let h = geo.grid.h;
    let mut e_sum = vec![Vec3::ZERO; count];
    let mut found = vec![0.0f32; count];
    for k in directions {
        if k % reads.stride != reads.phase {
            continue;
        }
        let dir = geo.directions.get(k);
        for e in 0..count {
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
                found[e] += weight;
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
                e_sum[e] += l * weight;
                found[e] += weight;
            }
        }
    }
    (e_sum, found)
}
