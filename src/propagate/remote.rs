//! What one process of a partitioned build (see
//! [`crate::field::partition`]) needs of the subfields the others hold:
//! the sources of its mirror and glass slots and of its glossy lobes'
//! samples that lie in their subfields (each asked once of the process
//! holding it), the unshot specular radiance of the slots such sources are
//! (sent each cycle by their holders, to each process only what it asked
//! for), and the per-subfield sums of the energy books and the statics
//! (each summed in one process's order).

use super::share::{exchange_words, gather_words, Share};
use super::statics::{subfield_sources, Asked, Source, Sources};
use crate::field::directions::Oriented;
use crate::field::specular::{Half3, Slots};
use crate::field::FieldGeometry;
use glam::Vec3;
use rayon::prelude::*;

/// Subfields whose sources are found between two exchanges of the
/// look-ups that reach other processes' subfields (bounds its memory: a
/// glossy subfield asks about half its lobes' samples).
const SOURCE_BATCH: usize = 8;

/// Words of one [`Asked`] look-up as exchanged: direction (with its flip
/// in the top bit), point, primitive and tolerance.
const ASKED_WORDS: usize = 6;

/// The [`Sources`] of every subfield this process holds (empty for the
/// others), a batch at a time: look-ups in its own subfields answered
/// here, the others sent to the process holding the subfield looked in
/// (`answer` finds a source in a subfield this process holds) and
/// answered by it (a glossy lobe of `glossy_samples` samples asks only
/// about its samples in other processes' subfields).
pub(super) fn sources_shared(
    geo: &FieldGeometry,
    slots: &[Slots],
    share: &dyn Share,
    glossy_samples: u32,
    answer: &(dyn Fn(Oriented, Vec3, u32, f32) -> Source + Sync),
) -> Vec<Sources> {
    let held: Vec<usize> = (0..geo.subfields.len()).filter(|&k| geo.holds(k)).collect();
    let rounds = max_over(share, held.len().div_ceil(SOURCE_BATCH) as u32) as usize;
    let mut out: Vec<Sources> = (0..geo.subfields.len())
        .map(|_| Default::default())
        .collect();
    let mut batches = held.chunks(SOURCE_BATCH);
    for _ in 0..rounds {
        let batch = batches.next().unwrap_or(&[]);
        let found: Vec<(Sources, Vec<Asked>)> = batch
            .par_iter()
            .map(|&k| {
                let asked = std::sync::Mutex::new(Vec::new());
                let look = |q: Asked| {
                    if geo.holds(q.o.index as usize) {
                        answer(q.o, q.x, q.prim, q.tol)
                    } else {
                        asked.lock().expect("one subfield's look-ups").push(q);
                        Source::NONE
                    }
                };
                let sources = subfield_sources(geo, slots, k, glossy_samples, &look);
                (
                    sources,
                    asked.into_inner().expect("one subfield's look-ups"),
                )
            })
            .collect();
        let all: Vec<&Asked> = found.iter().flat_map(|(_, a)| a).collect();
        let mut answers = ask_sources(geo, share, &all, answer).into_iter();
        drop(all);
        for (&k, (mut sources, asked)) in batch.iter().zip(found) {
            for q in &asked {
                let source = answers.next().unwrap_or(Source::NONE);
                sources.fill(q.target, source);
            }
            // The sparse specular sources ascend by slot (by sample).
            sources.finish();
            out[k] = sources;
        }
    }
    out
}

/// The largest of every process's `value`.
fn max_over(share: &dyn Share, value: u32) -> u32 {
    gather_words(share, &[value])
        .iter()
        .filter_map(|w| w.first().copied())
        .max()
        .unwrap_or(value)
}

/// Each of this process's look-ups `asked` sent to the process holding the
/// subfield it looks in, which answers it; the answers, in order.
fn ask_sources(
    geo: &FieldGeometry,
    share: &dyn Share,
    asked: &[&Asked],
    answer: &(dyn Fn(Oriented, Vec3, u32, f32) -> Source + Sync),
) -> Vec<Source> {
    let part = geo.partition.as_ref().expect("a partitioned geometry");
    let holder = |q: &Asked| part.owner[q.o.index as usize] as usize;
    let mut to = vec![Vec::new(); share.ranks()];
    for q in asked {
        let mine = &mut to[holder(q)];
        mine.push(q.o.index | (q.o.flipped as u32) << 31);
        mine.extend(q.x.to_array().map(f32::to_bits));
        mine.push(q.prim);
        mine.push(q.tol.to_bits());
    }
    let questions = exchange_words(share, &to);
    drop(to);
    // Per process, per question it sent here (all in subfields held
    // here): its source.
    let replies: Vec<Vec<u32>> = questions
        .par_iter()
        .map(|words| {
            words
                .chunks_exact(ASKED_WORDS)
                .flat_map(|w| {
                    let o = Oriented {
                        index: w[0] & !(1 << 31),
                        flipped: w[0] >> 31 == 1,
                    };
                    let x = Vec3::new(
                        f32::from_bits(w[1]),
                        f32::from_bits(w[2]),
                        f32::from_bits(w[3]),
                    );
                    let source = answer(o, x, w[4], f32::from_bits(w[5]));
                    [source.element, source.specular]
                })
                .collect()
        })
        .collect();
    drop(questions);
    let theirs = exchange_words(share, &replies);
    drop(replies);
    let mut at = vec![0usize; theirs.len()];
    asked
        .iter()
        .map(|q| {
            let o = holder(q);
            let w = &theirs[o][at[o]..at[o] + 2];
            at[o] += 2;
            Source {
                element: w[0],
                specular: w[1],
            }
        })
        .collect()
}

/// The global specular slots in other processes' subfields whose unshot
/// radiance this process reads each cycle (of `wanted`), ascending, and
/// per process the slots of this process's subfields it reads (each
/// process's list sent to the holders once; empty without a partition).
pub(super) fn remote_slots(
    geo: &FieldGeometry,
    share: &dyn Share,
    spec_bases: &[u32],
    wanted: impl Iterator<Item = u32>,
) -> (Vec<u32>, Vec<Vec<u32>>) {
    let Some(part) = geo.partition.as_ref() else {
        return (Vec::new(), Vec::new());
    };
    let owner_of = |g: u32| part.owner[spec_bases.partition_point(|&b| b <= g) - 1] as usize;
    let mut mine: Vec<u32> = wanted.filter(|&g| owner_of(g) != part.rank).collect();
    mine.sort_unstable();
    mine.dedup();
    let mut to = vec![Vec::new(); share.ranks()];
    for &g in &mine {
        to[owner_of(g)].push(g);
    }
    let serve = exchange_words(share, &to);
    (mine, serve)
}

/// The unshot radiance of every slot of `wanted` (this process's
/// [`remote_slots`], ascending), each sent by the process holding it, as
/// this process sends the slots of its own subfields each process asked
/// for (`serve`, per process): `values(k, s)` is slot `s` of held subfield
/// `k`.
pub(super) fn exchange_specular(
    geo: &FieldGeometry,
    share: &dyn Share,
    spec_bases: &[u32],
    (wanted, serve): (&[u32], &[Vec<u32>]),
    values: &dyn Fn(usize, usize) -> Half3,
) -> Vec<Half3> {
    let locate = |g: u32| {
        let k = spec_bases.partition_point(|&b| b <= g) - 1;
        (k, (g - spec_bases[k]) as usize)
    };
    let to: Vec<Vec<u32>> = serve
        .iter()
        .map(|slots| {
            let mut words = Vec::with_capacity(2 * slots.len());
            for &g in slots {
                let (k, s) = locate(g);
                let v: [u16; 3] = bytemuck::cast(values(k, s));
                words.extend([v[0] as u32 | (v[1] as u32) << 16, v[2] as u32]);
            }
            words
        })
        .collect();
    let all = exchange_words(share, &to);
    let part = geo.partition.as_ref().expect("a partitioned geometry");
    let mut at = vec![0usize; all.len()];
    wanted
        .iter()
        .map(|&g| {
            let o = part.owner[locate(g).0] as usize;
            let w = &all[o][at[o]..at[o] + 2];
            at[o] += 2;
            bytemuck::cast([w[0] as u16, (w[0] >> 16) as u16, w[1] as u16])
        })
        .collect()
}

/// Per subfield, its own value where this process holds it and the
/// holder's elsewhere (every process calls it with its own).
pub(super) fn complete_per_subfield(
    geo: &FieldGeometry,
    share: &dyn Share,
    values: Vec<[Vec3; 2]>,
) -> Vec<[Vec3; 2]> {
    let Some(part) = geo.partition.as_ref() else {
        return values;
    };
    let mut mine = Vec::new();
    for (k, v) in values.iter().enumerate() {
        if part.holds(k) {
            for c in v {
                mine.extend(c.to_array().map(f32::to_bits));
            }
        }
    }
    let all = gather_words(share, &mine);
    let mut at = vec![0usize; all.len()];
    (0..values.len())
        .map(|k| {
            let o = part.owner[k] as usize;
            let w = &all[o][at[o]..at[o] + 6];
            at[o] += 6;
            let f = |i: usize| {
                Vec3::new(
                    f32::from_bits(w[i]),
                    f32::from_bits(w[i + 1]),
                    f32::from_bits(w[i + 2]),
                )
            };
            [f(0), f(3)]
        })
        .collect()
}

/// Every subfield's specular slot count, each from the process holding it.
pub(super) fn slot_counts(geo: &FieldGeometry, share: &dyn Share, slots: &[Slots]) -> Vec<u32> {
    let Some(part) = geo.partition.as_ref() else {
        return slots.iter().map(|s| s.len() as u32).collect();
    };
    let mine: Vec<u32> = (0..slots.len())
        .filter(|&k| part.holds(k))
        .map(|k| slots[k].len() as u32)
        .collect();
    let all = gather_words(share, &mine);
    let mut at = vec![0usize; all.len()];
    (0..slots.len())
        .map(|k| {
            let o = part.owner[k] as usize;
            at[o] += 1;
            all[o][at[o] - 1]
        })
        .collect()
}
