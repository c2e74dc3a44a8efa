//! What one process of a partitioned build (see
//! [`crate::field::partition`]) needs of the subfields the others hold:
//! the sources of its mirror and glass slots that lie in their subfields
//! (asked once), the unshot specular radiance of the slots such sources are
//! (exchanged each cycle, only those asked for), and the per-subfield sums
//! of the energy books and the statics (each summed in one process's order).

use super::share::{gather_words, Share};
use super::statics::{subfield_sources, Asked, Source, Sources, Target};
use crate::field::directions::Oriented;
use crate::field::specular::{Half3, Slots};
use crate::field::FieldGeometry;
use glam::Vec3;
use rayon::prelude::*;

/// Subfields whose sources are found between two exchanges of the
/// look-ups that reach other processes' subfields (bounds its memory).
const SOURCE_BATCH: usize = 32;

/// Words of one [`Asked`] look-up as exchanged: direction (with its flip
/// in the top bit), point, primitive and tolerance.
const ASKED_WORDS: usize = 6;

/// The [`Sources`] of every subfield this process holds (empty for the
/// others), a batch at a time: look-ups in its own subfields answered
/// here, the others asked of every process (`answer` finds a source in a
/// subfield this process holds) and answered by the one holding it.
pub(super) fn sources_shared(
    geo: &FieldGeometry,
    slots: &[Slots],
    share: &dyn Share,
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
                let sources = subfield_sources(geo, slots, k, &look);
                (
                    sources,
                    asked.into_inner().expect("one subfield's look-ups"),
                )
            })
            .collect();
        let all: Vec<&Asked> = found.iter().flat_map(|(_, a)| a).collect();
        let mut answers = ask_sources(geo, share, &all, answer).into_iter();
        for (&k, (mut sources, asked)) in batch.iter().zip(found) {
            for q in &asked {
                let source = answers.next().unwrap_or(Source::NONE);
                fill_source(&mut sources, q.target, source);
            }
            // The sparse specular sources ascend by slot.
            sources.0 .1.sort_unstable_by_key(|&(slot, _)| slot);
            out[k] = sources;
        }
    }
    out
}

/// Puts `source`, found for `target`, into a subfield's `sources`.
fn fill_source(sources: &mut Sources, target: Target, source: Source) {
    let ((elements, specular), (_, glass)) = sources;
    match target {
        Target::Mirror(slot) => {
            elements[slot as usize] = source.element;
            if source.specular != super::statics::NO_SOURCE {
                specular.push((slot, source.specular));
            }
        }
        Target::Reflected(i) => glass[i as usize].reflected = source,
        Target::Refracted(i) => glass[i as usize].refracted = source,
    }
}

/// The largest of every process's `value`.
fn max_over(share: &dyn Share, value: u32) -> u32 {
    gather_words(share, &[value])
        .iter()
        .filter_map(|w| w.first().copied())
        .max()
        .unwrap_or(value)
}

/// Every process's look-ups `asked` exchanged; each process answers
/// those in subfields it holds; this process's answers, in order.
fn ask_sources(
    geo: &FieldGeometry,
    share: &dyn Share,
    asked: &[&Asked],
    answer: &(dyn Fn(Oriented, Vec3, u32, f32) -> Source + Sync),
) -> Vec<Source> {
    let mut mine = Vec::with_capacity(asked.len() * ASKED_WORDS);
    for q in asked {
        mine.push(q.o.index | (q.o.flipped as u32) << 31);
        mine.extend(q.x.to_array().map(f32::to_bits));
        mine.push(q.prim);
        mine.push(q.tol.to_bits());
    }
    let questions = gather_words(share, &mine);
    drop(mine);
    let rank = share.rank();
    // Per question of every process, in order: its source where this
    // process holds the subfield looked in (else none; its holder answers).
    let replies: Vec<u32> = questions
        .par_iter()
        .flat_map_iter(|words| words.chunks_exact(ASKED_WORDS))
        .flat_map_iter(|w| {
            let o = Oriented {
                index: w[0] & !(1 << 31),
                flipped: w[0] >> 31 == 1,
            };
            let source = if geo.holds(o.index as usize) {
                let x = Vec3::new(
                    f32::from_bits(w[1]),
                    f32::from_bits(w[2]),
                    f32::from_bits(w[3]),
                );
                answer(o, x, w[4], f32::from_bits(w[5]))
            } else {
                Source::NONE
            };
            [source.element, source.specular]
        })
        .collect();
    let before: usize = questions[..rank]
        .iter()
        .map(|w| w.len() / ASKED_WORDS)
        .sum();
    let count = asked.len();
    let directions: Vec<usize> = questions[rank]
        .chunks_exact(ASKED_WORDS)
        .map(|w| (w[0] & !(1 << 31)) as usize)
        .collect();
    drop(questions);
    let theirs = gather_words(share, &replies);
    drop(replies);
    let part = geo.partition.as_ref().expect("a partitioned geometry");
    (0..count)
        .map(|q| {
            let from = &theirs[part.owner[directions[q]] as usize];
            let w = &from[2 * (before + q)..2 * (before + q) + 2];
            Source {
                element: w[0],
                specular: w[1],
            }
        })
        .collect()
}

/// The global specular slots whose unshot radiance this process reads
/// from other processes each cycle, and those every process reads: the
/// exchanged set, ascending (empty without a partition).
pub(super) fn remote_slots(
    geo: &FieldGeometry,
    share: &dyn Share,
    spec_bases: &[u32],
    wanted: impl Iterator<Item = u32>,
) -> Vec<u32> {
    if geo.partition.is_none() {
        return Vec::new();
    }
    let owner_of = |g: u32| spec_bases.partition_point(|&b| b <= g) - 1;
    let mut mine: Vec<u32> = wanted.filter(|&g| !geo.holds(owner_of(g))).collect();
    mine.sort_unstable();
    mine.dedup();
    let mut all: Vec<u32> = gather_words(share, &mine).concat();
    all.sort_unstable();
    all.dedup();
    all
}

/// The unshot radiance of every slot of `wanted` (ascending global slots,
/// the same on every process), each sent by the process holding it:
/// `values(k, s)` is slot `s` of held subfield `k`.
pub(super) fn exchange_specular(
    geo: &FieldGeometry,
    share: &dyn Share,
    spec_bases: &[u32],
    wanted: &[u32],
    values: &dyn Fn(usize, usize) -> Half3,
) -> Vec<Half3> {
    let locate = |g: u32| {
        let k = spec_bases.partition_point(|&b| b <= g) - 1;
        (k, (g - spec_bases[k]) as usize)
    };
    let mut mine: Vec<u32> = Vec::new();
    for &g in wanted {
        let (k, s) = locate(g);
        if geo.holds(k) {
            let v: [u16; 3] = bytemuck::cast(values(k, s));
            mine.extend([v[0] as u32 | (v[1] as u32) << 16, v[2] as u32]);
        }
    }
    let all = gather_words(share, &mine);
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
