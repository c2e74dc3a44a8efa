//! The paper's push: every ray carrying unshot radiance deposits its power
//! into the receiving element and the rays of its reflected directions.

use super::direct::lights_direct;
use super::gather::faces_back;
use super::share::Share;
use super::statics::unshot_out;
use super::{PropagationParams, SceneRays, Unshot, GATHER_STEPS};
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
    progress(GATHER_STEPS);
    let subfields: Vec<usize> = (0..geo.subfields.len()).collect();
    // Between processes, the subfields of each batch are dealt out in turn
    // and every process adds every batch's deposits in the same order.
    let (rank, ranks) = (share.rank(), share.ranks());
    for batch in subfields.chunks(PAPER_BATCH) {
        let mut deposits: Vec<Vec<PaperDeposit>> = batch
            .par_iter()
            .map(|&k| {
                if paper_owner(geo, k, ranks) != rank {
                    progress(1);
                    return Vec::new();
                }
                let list = paper_deposits(geo, params, slots, unshot, k, &element_cos);
                progress(1);
                list
            })
            .collect();
        if ranks > 1 {
            complete_deposits(geo, share, batch, &mut deposits);
        }
        for deposit in deposits.into_iter().flatten() {
            receivers.add(geo, slots, deposit);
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
        remote: Vec::new(),
    }
}

/// The process that finds subfield `k`'s deposits: the one holding it in a
/// partitioned build, else process `k % ranks`.
fn paper_owner(geo: &FieldGeometry, k: usize, ranks: usize) -> usize {
    match &geo.partition {
        Some(part) => part.owner[k] as usize,
        None => k % ranks,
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

    /// Adds one deposit (in a partitioned build, a specular one only where
    /// this process holds its subfield, finding its slot there first).
    fn add(&mut self, geo: &FieldGeometry, slots: &[Slots], deposit: PaperDeposit) {
        let deposit = match deposit {
            PaperDeposit::Specular { subfield, .. } if !geo.holds(subfield as usize) => return,
            PaperDeposit::Unresolved(u) if !geo.holds(u.subfield as usize) => return,
            PaperDeposit::Unresolved(u) => match u.resolve(geo, slots) {
                Some(d) => d,
                None => return,
            },
            d => d,
        };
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
            PaperDeposit::Unresolved(_) => {}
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
/// `share` found (see [`paper_owner`]).
pub(super) fn complete_deposits(
    geo: &FieldGeometry,
    share: &dyn Share,
    batch: &[usize],
    deposits: &mut [Vec<PaperDeposit>],
) {
    let (rank, ranks) = (share.rank(), share.ranks());
    // Per list: its length, then per deposit its kind and its words.
    let mut mine: Vec<u32> = Vec::new();
    for (&k, list) in batch.iter().zip(deposits.iter()) {
        if paper_owner(geo, k, ranks) != rank {
            continue;
        }
        mine.push(list.len() as u32);
        for d in list {
            d.encode(&mut mine);
        }
    }
    let words = super::share::gather_words(share, &mine);
    let mut at = vec![0usize; ranks];
    for (&k, list) in batch.iter().zip(deposits.iter_mut()) {
        let o = paper_owner(geo, k, ranks);
        if o == rank || o >= words.len() {
            continue;
        }
        let words = &words[o];
        let count = words.get(at[o]).copied().unwrap_or(0) as usize;
        at[o] += 1;
        list.clear();
        for _ in 0..count {
            match PaperDeposit::decode(words.get(at[o]..).unwrap_or(&[])) {
                Some((d, used)) => {
                    list.push(d);
                    at[o] += used;
                }
                None => break,
            }
        }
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
    /// Radiance into the ray of a subfield another process holds, its slot
    /// to be found there (a partitioned build).
    Unresolved(Unresolved),
}

/// A specular deposit into subfield `subfield` (another process's) at
/// `x`, on the T-intersection of primitive side `prim` within `tol` whose
/// light leaves along the oriented direction (`flipped`: `-w`).
#[derive(Clone, Copy)]
pub(super) struct Unresolved {
    subfield: u32,
    flipped: bool,
    x: Vec3,
    prim: u32,
    tol: f32,
    radiance: Vec3,
}

impl Unresolved {
    /// The deposit into the slot the one-process push finds (none where it
    /// finds none), in the subfield this process holds.
    fn resolve(&self, geo: &FieldGeometry, slots: &[Slots]) -> Option<PaperDeposit> {
        let k2 = self.subfield as usize;
        let (i2, j2) = geo.nearest_cell(k2, self.x);
        let t2 = geo.tint_near(k2, i2, j2, self.x, self.prim, self.tol)?;
        (geo.subfields[k2].along_w(t2) != self.flipped).then(|| PaperDeposit::Specular {
            subfield: self.subfield,
            slot: slots[k2].get(t2),
            radiance: self.radiance,
        })
    }
}

fn vec3_words(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

fn words_vec3(w: &[u32]) -> Vec3 {
    Vec3::new(
        f32::from_bits(w[0]),
        f32::from_bits(w[1]),
        f32::from_bits(w[2]),
    )
}

impl PaperDeposit {
    /// Appends the deposit's words: its kind, then its fields.
    fn encode(&self, out: &mut Vec<u32>) {
        match *self {
            PaperDeposit::Diffuse { element, power } => {
                out.extend([0, element]);
                out.extend(vec3_words(power));
            }
            PaperDeposit::Specular {
                subfield,
                slot,
                radiance,
            } => {
                out.extend([1, subfield, slot]);
                out.extend(vec3_words(radiance));
            }
            PaperDeposit::Unresolved(u) => {
                out.extend([2, u.subfield | (u.flipped as u32) << 31]);
                out.extend(vec3_words(u.x));
                out.extend([u.prim, u.tol.to_bits()]);
                out.extend(vec3_words(u.radiance));
            }
        }
    }

    /// The deposit [`Self::encode`] wrote at the start of `w`, and its words.
    fn decode(w: &[u32]) -> Option<(PaperDeposit, usize)> {
        match *w.first()? {
            0 if w.len() >= 5 => Some((
                PaperDeposit::Diffuse {
                    element: w[1],
                    power: words_vec3(&w[2..5]),
                },
                5,
            )),
            1 if w.len() >= 6 => Some((
                PaperDeposit::Specular {
                    subfield: w[1],
                    slot: w[2],
                    radiance: words_vec3(&w[3..6]),
                },
                6,
            )),
            2 if w.len() >= 10 => Some((
                PaperDeposit::Unresolved(Unresolved {
                    subfield: w[1] & !(1 << 31),
                    flipped: w[1] >> 31 == 1,
                    x: words_vec3(&w[2..5]),
                    prim: w[5],
                    tol: f32::from_bits(w[6]),
                    radiance: words_vec3(&w[7..10]),
                }),
                10,
            )),
            _ => None,
        }
    }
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
        let tol = depth_tolerance(geo.grid.h, out_dir.dot(n));
        if !geo.holds(k2) {
            // Another process holds the ray: it finds the slot.
            let dw2 = geo.directions.get(k2).weight;
            out.push(PaperDeposit::Unresolved(Unresolved {
                subfield: k2 as u32,
                flipped: o.flipped,
                x,
                prim: prim_id,
                tol,
                radiance: share * l * (dir.weight / dw2),
            }));
            return;
        }
        let (i2, j2) = geo.nearest_cell(k2, x);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deposits_cross_processes_as_they_were() {
        let v = Vec3::new(0.25, -1.5e-7, 3.0);
        let deposits = [
            PaperDeposit::Diffuse {
                element: 7,
                power: v,
            },
            PaperDeposit::Specular {
                subfield: 3,
                slot: 11,
                radiance: v * 2.0,
            },
            PaperDeposit::Unresolved(Unresolved {
                subfield: 675,
                flipped: true,
                x: Vec3::new(-0.5, 0.125, 1.0),
                prim: 9,
                tol: 0.01,
                radiance: v,
            }),
        ];
        let mut words = Vec::new();
        for d in &deposits {
            d.encode(&mut words);
        }
        let mut at = 0;
        let mut back = Vec::new();
        while let Some((d, used)) = PaperDeposit::decode(&words[at..]) {
            back.push(d);
            at += used;
        }
        assert_eq!(at, words.len());
        let mut again = Vec::new();
        for d in &back {
            d.encode(&mut again);
        }
        assert_eq!(again, words);
        match back[2] {
            PaperDeposit::Unresolved(u) => {
                assert!(u.flipped && u.subfield == 675 && u.prim == 9 && u.tol == 0.01)
            }
            _ => panic!("an unresolved deposit came back as another kind"),
        }
        assert!(PaperDeposit::decode(&words[..4]).is_none());
    }
}
