//! The paper's push: every ray carrying unshot radiance deposits its power
//! into the receiving element and the rays of its reflected directions.

use super::direct::lights_direct;
use super::gather::faces_back;
use super::share::Share;
use super::statics::unshot_out;
use super::{PropagationParams, SceneRays, Unshot, CHUNKS};
use crate::field::specular::{Half3, Slots};
use crate::field::{FieldGeometry, NO_ELEMENT};
use crate::sampling::{glossy_directions, hash};
use crate::tolerance::depth_tolerance;
use glam::Vec3;
use rayon::prelude::*;

/// The paper's push, one cycle: sequential so that scattered deposits are
/// deterministic.
#[allow(clippy::too_many_arguments)] // the cycle's inputs and the processes sharing it
pub(super) fn push_paper(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    unshot: &Unshot,
    rays: &dyn SceneRays,
    cycle: u32,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> Unshot {
    let mut receivers = Receivers::new(geo, unshot, cycle);
    let element_cos = element_cosines(geo);
    // Progressive refinement shoots in descending order of unshot power; here
    // every deposit goes to the next cycle, so the order fixes only the
    // order of summation: one pass over the T-intersections (in subfield,
    // ray and depth order) does the shooting of every object at once. The
    // deposits of a batch of subfields are found in parallel and added in
    // that order, so the sums are the same whatever the thread count.
    progress(CHUNKS as u64);
    let subfields: Vec<usize> = (0..geo.subfields.len()).collect();
    // Between processes, the subfields of each batch are dealt out in turn
    // and every process adds every batch's deposits in the same order.
    let (rank, ranks) = (share.rank(), share.ranks());
    for batch in subfields.chunks(PAPER_BATCH) {
        let mut deposits: Vec<Vec<PaperDeposit>> = batch
            .par_iter()
            .map(|&k| {
                if k % ranks != rank {
                    progress(1);
                    return Vec::new();
                }
                let list = paper_deposits(geo, params, slots, unshot, k, &element_cos);
                progress(1);
                list
            })
            .collect();
        if ranks > 1 {
            complete_deposits(share, batch, &mut deposits);
        }
        for deposit in deposits.into_iter().flatten() {
            receivers.add(deposit);
        }
    }
    let (mut irradiance, specular) = receivers.finish();
    // The paper has only emitting surfaces; lights that are no surface are
    // sampled for the first bounce as in the smooth transport.
    let delivered = if unshot.emission {
        lights_direct(geo, params, rays, share, &unshot.statics, &mut irradiance)
    } else {
        Vec3::ZERO
    };
    Unshot {
        irradiance,
        specular,
        emission: false,
        mirrored_emission: false,
        delivered,
        statics: unshot.statics.clone(),
    }
}

/// Each element's `|cos|` between its normal and its subfield's direction
/// (at least 1e-3): a deposit's power over the element's projected cell.
fn element_cosines(geo: &FieldGeometry) -> Vec<f32> {
    let elements = &geo.elements;
    (0..elements.len())
        .map(|e| {
            elements.normal[e]
                .dot(geo.directions.get(elements.subfield[e] as usize).w)
                .abs()
                .max(1e-3)
        })
        .collect()
}

/// What a cycle of the push deposits: per element, an accumulator and the
/// cycle it was last written in (the paper's cycle-number trick instead of
/// a reset pass), and per specular slot its radiance.
struct Receivers {
    accumulator: Vec<(Vec3, u32)>,
    specular: Vec<Vec<Vec3>>,
    cycle: u32,
}

impl Receivers {
    /// Nothing deposited yet in `cycle`.
    fn new(geo: &FieldGeometry, unshot: &Unshot, cycle: u32) -> Self {
        Receivers {
            accumulator: vec![(Vec3::ZERO, u32::MAX); geo.elements.len()],
            specular: unshot
                .specular
                .iter()
                .map(|s| vec![Vec3::ZERO; s.len()])
                .collect(),
            cycle,
        }
    }

    /// Adds one deposit.
    fn add(&mut self, deposit: PaperDeposit) {
        match deposit {
            PaperDeposit::Diffuse { element, power } => {
                let acc = &mut self.accumulator[element as usize];
                if acc.1 != self.cycle {
                    *acc = (Vec3::ZERO, self.cycle); // the cycle-number trick
                }
                acc.0 += power;
            }
            PaperDeposit::Specular {
                subfield,
                slot,
                radiance,
            } => self.specular[subfield as usize][slot as usize] += radiance,
        }
    }

    /// The irradiance per element (zero where nothing arrived this cycle)
    /// and the specular radiance per slot, in half floats.
    fn finish(self) -> (Vec<Vec3>, Vec<Vec<Half3>>) {
        let cycle = self.cycle;
        let irradiance = self
            .accumulator
            .into_iter()
            .map(|(e, c)| if c == cycle { e } else { Vec3::ZERO })
            .collect();
        let specular = self
            .specular
            .into_iter()
            .map(|v| v.into_iter().map(Half3::new).collect())
            .collect();
        (irradiance, specular)
    }
}

/// Fills the deposit lists of `batch`'s subfields that other processes of
/// `share` found (subfield `k` is process `k % ranks`'s).
pub(super) fn complete_deposits(
    share: &dyn Share,
    batch: &[usize],
    deposits: &mut [Vec<PaperDeposit>],
) {
    let (rank, ranks) = (share.rank(), share.ranks());
    // Per list: its length, then 6 words per deposit (kind, index, slot, RGB).
    let mut mine: Vec<u32> = Vec::new();
    for (&k, list) in batch.iter().zip(deposits.iter()) {
        if k % ranks != rank {
            continue;
        }
        mine.push(list.len() as u32);
        for d in list {
            let (kind, index, slot, v) = match *d {
                PaperDeposit::Diffuse { element, power } => (0, element, 0, power),
                PaperDeposit::Specular {
                    subfield,
                    slot,
                    radiance,
                } => (1, subfield, slot, radiance),
            };
            mine.extend([
                kind,
                index,
                slot,
                v.x.to_bits(),
                v.y.to_bits(),
                v.z.to_bits(),
            ]);
        }
    }
    let words: Vec<Vec<u32>> = share
        .all_gather(bytemuck::cast_slice(&mine))
        .iter()
        .map(|bytes| {
            bytes
                .chunks_exact(4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        })
        .collect();
    let mut at = vec![0usize; ranks];
    for (&k, list) in batch.iter().zip(deposits.iter_mut()) {
        let o = k % ranks;
        if o == rank || o >= words.len() {
            continue;
        }
        let words = &words[o];
        let count = words.get(at[o]).copied().unwrap_or(0) as usize;
        at[o] += 1;
        let records = words.get(at[o]..at[o] + 6 * count).unwrap_or(&[]);
        at[o] += 6 * count;
        list.clear();
        list.extend(records.chunks_exact(6).map(|w| {
            let v = Vec3::new(
                f32::from_bits(w[3]),
                f32::from_bits(w[4]),
                f32::from_bits(w[5]),
            );
            if w[0] == 0 {
                PaperDeposit::Diffuse {
                    element: w[1],
                    power: v,
                }
            } else {
                PaperDeposit::Specular {
                    subfield: w[1],
                    slot: w[2],
                    radiance: v,
                }
            }
        }));
    }
}

/// Subfields whose paper-push deposits are found at once (in parallel)
/// before being added in order: enough for the threads, few enough that
/// the batch's deposit lists stay small (a few MiB each at n = 300).
pub(super) const PAPER_BATCH: usize = 16;

/// What the paper's push adds to the next cycle from one lit segment.
pub(super) enum PaperDeposit {
    /// Power into a diffuse element's accumulator.
    Diffuse { element: u32, power: Vec3 },
    /// Radiance into a specular slot of a subfield.
    Specular {
        subfield: u32,
        slot: u32,
        radiance: Vec3,
    },
}

/// The paper push's deposits from the T-intersections of subfield `k`, in
/// ray and depth order: each lit segment's unshot light into the element
/// nearest the receiver's normal and, off a specular receiver, into the ray
/// nearest the reflected direction (or a glossy cone's).
pub(super) fn paper_deposits(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    unshot: &Unshot,
    k: usize,
    element_cos: &[f32],
) -> Vec<PaperDeposit> {
    let sub = &geo.subfields[k];
    let dir = geo.directions.get(k);
    let mut out = Vec::new();
    for (i, j, range) in sub.rays() {
        for s in range.clone() {
            let Some(r) = sub.partner(s, &range) else {
                continue;
            };
            if !faces_back(sub, s, r) {
                continue; // hits a back face: absorbed
            }
            let l = unshot_out(geo, slots, unshot, k, s);
            if l == Vec3::ZERO {
                continue;
            }
            let material = geo.material_of(sub.prim(r));
            // Diffuse: into the accumulator nearest the normal.
            let e = sub.element(r);
            if material.kd != Vec3::ZERO && e != NO_ELEMENT {
                out.push(PaperDeposit::Diffuse {
                    element: e,
                    power: l * (dir.weight * element_cos[e as usize]),
                });
            }
            // Specular: into the ray nearest the reflected direction (or a cone).
            if material.is_specular() {
                let arriving = Arriving {
                    k,
                    cell: (i, j),
                    from: s,
                    at: r,
                    radiance: l,
                };
                specular_deposits(geo, params, slots, &arriving, &mut out);
            }
        }
    }
    out
}

/// Unshot radiance arriving along a ray of subfield `k`: from its
/// T-intersection `from` at `at`, on ray `cell`.
struct Arriving {
    k: usize,
    cell: (i32, i32),
    from: usize,
    at: usize,
    radiance: Vec3,
}

/// The deposits of a specular receiver: into the rays nearest its mirrored
/// direction (a glossy lobe's directions) and, through glass, its refracted
/// direction at its twin, each power-preserving (`L' dw' = ks L dw`).
fn specular_deposits(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    arriving: &Arriving,
    out: &mut Vec<PaperDeposit>,
) {
    let Arriving {
        k,
        cell: (i, j),
        from: s,
        at: r,
        radiance: l,
    } = *arriving;
    let sub = &geo.subfields[k];
    let dir = geo.directions.get(k);
    let material = geo.material_of(sub.prim(r));
    let prim_id = sub.primitive(r);
    let (x, n) = geo.surface_at(k, i, j, r);
    let back = -geo.leaving(k, s);
    // The coat's reflectance at the angle of arrival (the reflected
    // direction makes the same angle).
    let flipped = geo.primitives[prim_id as usize].flipped;
    let ks = geo
        .material_at(prim_id, x)
        .specular_on(back.dot(n).abs(), flipped);
    let mut deposit = |out_dir: Vec3, share: Vec3, prim_id: u32| {
        let o = geo.directions.nearest(out_dir);
        let k2 = o.index as usize;
        let (i2, j2) = geo.nearest_cell(k2, x);
        let tol = depth_tolerance(geo.grid.h, out_dir.dot(n));
        if let Some(t2) = geo.tint_near(k2, i2, j2, x, prim_id, tol) {
            let sub2 = &geo.subfields[k2];
            let along_plus = !o.flipped;
            if sub2.along_w(t2) == along_plus {
                let dw2 = geo.directions.get(k2).weight;
                out.push(PaperDeposit::Specular {
                    subfield: k2 as u32,
                    slot: slots[k2].get(t2),
                    radiance: share * l * (dir.weight / dw2),
                });
            }
        }
    };
    if material.is_glossy() {
        let count = params.glossy_samples.max(1);
        let seed = hash(k as u32 ^ hash(r as u32));
        for d in glossy_directions(n, back, material.glossiness, count, seed) {
            deposit(d, ks / count as f32, prim_id);
        }
    } else {
        deposit(2.0 * back.dot(n) * n - back, ks, prim_id);
    }
    // Glass passes the rest on into the ray of its refracted direction at
    // the other side of its surface (its twin); the radiance grows by the
    // index ratio squared going in.
    let twin = geo.twins[prim_id as usize];
    if let (Some(glass), true) = (material.glass(), twin != crate::field::primitive::NO_TWIN) {
        if let Some((far, factor)) = glass.transmitted(back, n, flipped) {
            // `factor` is the gathering direction's (over the gain);
            // pushed, the light gains it going in.
            let gain = glass.radiance_gain(flipped);
            deposit(far, factor * (gain * gain), twin);
        }
    }
}
