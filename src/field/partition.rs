//! A field's subfields split between the processes of an MPI job: which
//! process holds (rasterises, links, propagates and writes) which subfield,
//! and the geometry one process builds of its own subfields, its elements'
//! links across the others' answered by a collective exchange.
//!
//! Subfields are independent in rasterisation; what crosses processes is
//! the element list (every process holds every element) and the linking's
//! search of an element's own subfield, which may be another process's.

use super::directions::DirectionSet;
use super::elements::{element_search_order, ElementSearch, Elements};
use super::geometry::{surface_of, Linking};
use super::primitive::{PrimKind, Primitive};
use super::{FieldGeometry, NO_ELEMENT};
use crate::share::{gather_words, split_by_weight, Share};
use glam::Vec3;
use rayon::prelude::*;

/// Which process holds each subfield.
#[derive(Debug)]
pub struct Partition {
    /// This process.
    pub rank: usize,
    /// The processes.
    pub ranks: usize,
    /// Per subfield, the process that holds it.
    pub owner: Vec<u32>,
    /// T-intersections of all processes' subfields together.
    pub tints: u64,
    /// The specular slots whose unshot radiance the processes exchange
    /// each cycle (set when a propagation starts; for `--stats`).
    pub exchanged_slots: std::sync::atomic::AtomicU64,
}

impl Partition {
    /// The subfields split between `ranks` processes in contiguous runs of
    /// about equal `weights` (one per subfield, see [`subfield_weights`];
    /// each process at least one while there are enough). Any split gives
    /// the same field: the propagation's sums across subfields are exact.
    pub fn by_weight(weights: &[u64], rank: usize, ranks: usize) -> Self {
        let owner = split_by_weight(weights, ranks)
            .into_iter()
            .map(|o| o as u32)
            .collect();
        Partition {
            rank,
            ranks,
            owner,
            tints: 0,
            exchanged_slots: Default::default(),
        }
    }

    /// How the processes of a build of `scene` split its subfields (of
    /// `directions`; `primitives` as the field flattens the scene): by
    /// [`subfield_weights`], returned with the weights. The build and the
    /// memory check before it both split this way.
    pub fn of_scene(
        scene: &crate::scene::Scene,
        primitives: &[Primitive],
        directions: &DirectionSet,
        rank: usize,
        ranks: usize,
    ) -> (Self, Vec<u64>) {
        let specular = super::geometry::specular_primitives(scene, primitives);
        let weights = subfield_weights(primitives, &specular, directions);
        (Self::by_weight(&weights, rank, ranks), weights)
    }

    /// The share of `weights` this process holds.
    pub fn held_share(&self, weights: &[u64]) -> f64 {
        let total: u64 = weights.iter().sum();
        let mine: u64 = (0..weights.len())
            .filter(|&k| self.holds(k))
            .map(|k| weights[k])
            .sum();
        mine as f64 / total.max(1) as f64
    }

    /// Whether this process holds subfield `k`.
    #[inline]
    pub fn holds(&self, k: usize) -> bool {
        self.owner[k] as usize == self.rank
    }
}

/// Bytes a T-intersection of a specular primitive holds beyond a diffuse
/// one's while a build runs (its radiance three times in half floats and
/// its mirror source; `propagation_bytes`).
const SPECULAR_TINT_BYTES: f32 = 22.0;

/// Each subfield's expected memory in a build of `primitives` (`specular`
/// by primitive), in arbitrary units: per primitive its area seen along
/// the subfield's direction (T-intersections: a curved one's, half its
/// area), times the bytes of its T-intersections (10, and
/// [`SPECULAR_TINT_BYTES`] more for a specular one). What the processes of
/// a build split evenly.
pub fn subfield_weights(
    primitives: &[Primitive],
    specular: &[bool],
    directions: &DirectionSet,
) -> Vec<u64> {
    directions
        .directions()
        .par_iter()
        .map(|d| {
            let sum: f32 = primitives
                .iter()
                .zip(specular)
                .map(|(p, &spec)| {
                    let seen = match p.kind {
                        PrimKind::Sphere { .. } => 0.5 * p.area(),
                        PrimKind::Quad { edge_u, edge_v, .. } => {
                            edge_u.cross(edge_v).dot(d.w).abs()
                        }
                        PrimKind::Triangle {
                            corners: [a, b, c], ..
                        } => 0.5 * (b - a).cross(c - a).dot(d.w).abs(),
                    };
                    seen * if spec {
                        10.0 + SPECULAR_TINT_BYTES
                    } else {
                        10.0
                    }
                })
                .sum();
            // Units of a millionth of the scene's bounding squared radius
            // are fine enough; the sum only weighs subfields against each other.
            (sum as f64 * 1e6).ceil() as u64 + 1
        })
        .collect()
}

/// A link the searching process could not finish: T-intersection `t` of
/// primitive `prim` at `p`, whose search reached a subfield another
/// process holds at step `from` of [`element_search_order`].
#[derive(Clone, Copy)]
struct Pending {
    t: u32,
    prim: u32,
    p: Vec3,
    from: u32,
}

/// Subfields linked between two exchanges of unfinished links (bounds the
/// exchange's memory: at 2 ranks about half a subfield's T-intersections
/// are asked, 20 bytes each, and their pending records held).
const LINK_BATCH: usize = 8;

impl FieldGeometry {
    /// Pass 1 of the linking on a partitioned geometry: each process finds
    /// the elements of its own subfields, and every process assembles
    /// every process's in subfield order (the one-process numbering).
    /// Returns them with each held subfield's own element ids.
    pub(super) fn own_elements_shared(
        &self,
        diffuse: &[bool],
        share: &dyn Share,
    ) -> (Elements, Vec<Vec<u32>>) {
        let (held, own_ids) = self.own_elements(diffuse);
        // Per held subfield, in order: its count, then per element its
        // T-intersection, position, normal and primitive (8 words).
        let part = self.partition.as_ref().expect("a partitioned geometry");
        let mut mine: Vec<u32> = Vec::new();
        let mut start = 0;
        let mut counts = vec![0usize; self.subfields.len()];
        for &k in &held.subfield {
            counts[k as usize] += 1;
        }
        for (k, &count) in counts.iter().enumerate() {
            if !part.holds(k) {
                continue;
            }
            mine.push(count as u32);
            for e in start..start + count {
                mine.push(held.tint[e]);
                mine.extend(held.position[e].to_array().map(f32::to_bits));
                mine.extend(held.normal[e].to_array().map(f32::to_bits));
                mine.push(held.prim[e]);
            }
            start += count;
        }
        drop(held);
        let all = gather_words(share, &mine);
        drop(mine);
        let mut at = vec![0usize; all.len()];
        let mut elements = Elements::default();
        let mut own_ids = own_ids;
        for (k, ids) in own_ids.iter_mut().enumerate() {
            let o = part.owner[k] as usize;
            let words = &all[o];
            let count = words[at[o]] as usize;
            at[o] += 1;
            for w in words[at[o]..at[o] + 8 * count].chunks_exact(8) {
                let id = elements.len() as u32;
                if o == part.rank {
                    ids[w[0] as usize] = id;
                }
                let v = |c: &[u32]| {
                    Vec3::new(
                        f32::from_bits(c[0]),
                        f32::from_bits(c[1]),
                        f32::from_bits(c[2]),
                    )
                };
                elements.subfield.push(k as u32);
                elements.tint.push(w[0]);
                elements.position.push(v(&w[1..4]));
                elements.normal.push(v(&w[4..7]));
                elements.prim.push(w[7]);
            }
            at[o] += 8 * count;
        }
        (elements, own_ids)
    }

    /// Pass 2 of the linking on a partitioned geometry: each process links
    /// its own subfields, a batch at a time; the links whose search reaches
    /// another process's subfield are asked of every process, each answering
    /// from its own subfields, and the first subfield of the search that
    /// holds one gives it (the one-process answer).
    pub(super) fn links_shared(
        &self,
        linking: &Linking,
        share: &dyn Share,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Vec<Vec<u32>> {
        let part = self.partition.as_ref().expect("a partitioned geometry");
        let held: Vec<usize> = (0..self.subfields.len())
            .filter(|&k| part.holds(k))
            .collect();
        let rounds = gather_words(share, &[held.len().div_ceil(LINK_BATCH) as u32])
            .iter()
            .map(|w| w[0])
            .max()
            .unwrap_or(0) as usize;
        let mut links: Vec<Vec<u32>> = vec![Vec::new(); self.subfields.len()];
        let mut batches = held.chunks(LINK_BATCH);
        for _ in 0..rounds {
            let batch = batches.next().unwrap_or(&[]);
            let mut found: Vec<(Vec<u32>, Vec<Pending>)> = batch
                .par_iter()
                .map(|&k| {
                    let r = self.links_held(linking, k);
                    progress(1);
                    r
                })
                .collect();
            let answers = self.ask_links(linking, share, &found);
            let mut next = answers.into_iter();
            for (link, pending) in &mut found {
                for q in pending.iter() {
                    link[q.t as usize] = next.next().unwrap_or(NO_ELEMENT);
                }
            }
            for (&k, (link, _)) in batch.iter().zip(found) {
                links[k] = link;
            }
        }
        progress((self.subfields.len() - held.len()) as u64);
        links
    }

    /// The element of every T-intersection of held subfield `k`, with the
    /// links left unfinished because their search reaches another
    /// process's subfield.
    fn links_held(&self, linking: &Linking, k: usize) -> (Vec<u32>, Vec<Pending>) {
        let part = self.partition.as_ref().expect("a partitioned geometry");
        let search = self.element_search(linking);
        let sub = &self.subfields[k];
        let dir = self.directions.get(k);
        let mut link = vec![NO_ELEMENT; sub.len()];
        let mut pending = Vec::new();
        for (i, j, range) in sub.rays() {
            for t in range {
                if linking.own_ids[k][t] != NO_ELEMENT {
                    link[t] = linking.own_ids[k][t];
                    continue;
                }
                let id = sub.primitive(t);
                if !linking.diffuse[id as usize] {
                    continue;
                }
                let p = self.grid.point(dir, i, j, sub.depth(t));
                if let Some(e) = linking.in_table(id, p) {
                    link[t] = e;
                    continue;
                }
                let prim = &self.primitives[id as usize];
                let surface = surface_of(prim);
                let order = element_search_order(&self.directions, prim, self.planar(id), p);
                for (step, &kk) in order.iter().enumerate() {
                    if !part.holds(kk as usize) {
                        pending.push(Pending {
                            t: t as u32,
                            prim: id,
                            p,
                            from: step as u32,
                        });
                        break;
                    }
                    let e = search.search(kk as usize, surface, p);
                    if e != NO_ELEMENT {
                        link[t] = e;
                        break;
                    }
                }
            }
        }
        (link, pending)
    }

    /// The element direction of primitive `id` if it is planar.
    fn planar(&self, id: u32) -> Option<u32> {
        let planar = self.element_directions[id as usize];
        (planar != u32::MAX).then_some(planar)
    }

    /// The search of this process's subfields for elements.
    fn element_search<'a>(&'a self, linking: &'a Linking) -> ElementSearch<'a> {
        ElementSearch {
            grid: &self.grid,
            dirs: &self.directions,
            surfaces: &self.surfaces,
            subfields: &self.subfields,
            own_ids: linking.own_ids,
        }
    }

    /// Every process's unfinished links exchanged and answered: this
    /// process's answers, in the order of `found`'s pending lists.
    fn ask_links(
        &self,
        linking: &Linking,
        share: &dyn Share,
        found: &[(Vec<u32>, Vec<Pending>)],
    ) -> Vec<u32> {
        let part = self.partition.as_ref().expect("a partitioned geometry");
        let mut mine: Vec<u32> = Vec::new();
        for q in found.iter().flat_map(|(_, p)| p) {
            mine.push(q.prim);
            mine.extend(q.p.to_array().map(f32::to_bits));
            mine.push(q.from);
        }
        let asked = gather_words(share, &mine);
        drop(mine);
        let search = self.element_search(linking);
        // Per process's question, in order: the first step of its search
        // at a subfield this process holds that finds an element, and it.
        let answers: Vec<Vec<u32>> = asked
            .par_iter()
            .map(|words| {
                let mut out = Vec::with_capacity(words.len() / 5 * 2);
                for w in words.chunks_exact(5) {
                    let id = w[0];
                    let p = Vec3::new(
                        f32::from_bits(w[1]),
                        f32::from_bits(w[2]),
                        f32::from_bits(w[3]),
                    );
                    let prim = &self.primitives[id as usize];
                    let order = element_search_order(&self.directions, prim, self.planar(id), p);
                    let surface = surface_of(prim);
                    let hit = order
                        .iter()
                        .enumerate()
                        .skip(w[4] as usize)
                        .filter(|&(_, &kk)| part.holds(kk as usize))
                        .map(|(step, &kk)| (step as u32, search.search(kk as usize, surface, p)))
                        .find(|&(_, e)| e != NO_ELEMENT)
                        .unwrap_or((u32::MAX, NO_ELEMENT));
                    out.extend([hit.0, hit.1]);
                }
                out
            })
            .collect();
        // This process's questions come after the earlier processes'.
        let before: usize = asked[..part.rank].iter().map(|w| w.len() / 5).sum();
        let count = asked[part.rank].len() / 5;
        drop(asked);
        let flat: Vec<u32> = answers.concat();
        drop(answers);
        let theirs = gather_words(share, &flat);
        drop(flat);
        let mut best = vec![(u32::MAX, NO_ELEMENT); count];
        for words in &theirs {
            let words = &words[2 * before..2 * (before + count)];
            for (b, w) in best.iter_mut().zip(words.chunks_exact(2)) {
                if w[0] < b.0 {
                    *b = (w[0], w[1]);
                }
            }
        }
        best.into_iter().map(|(_, e)| e).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_subfield_goes_to_one_rank_in_contiguous_runs() {
        let even = vec![1; 10];
        let parts: Vec<Partition> = (0..3).map(|r| Partition::by_weight(&even, r, 3)).collect();
        assert_eq!(parts[0].owner, vec![0, 0, 0, 1, 1, 1, 1, 2, 2, 2]);
        for k in 0..10 {
            assert_eq!(
                parts.iter().filter(|p| p.holds(k)).count(),
                1,
                "subfield {k}"
            );
        }
        let two = Partition::by_weight(&even, 1, 2);
        assert_eq!(two.owner, vec![0, 0, 0, 0, 0, 1, 1, 1, 1, 1]);
        assert!(!two.holds(4) && two.holds(5));
        assert_eq!(two.held_share(&even), 0.5);
        // Heavier subfields, fewer of them.
        let heavy = Partition::by_weight(&[5, 5, 1, 1, 1, 1, 1, 1, 1, 1], 1, 2);
        assert_eq!(heavy.owner, vec![0, 0, 1, 1, 1, 1, 1, 1, 1, 1]);
        // Any number of ranks up to the subfields holds some.
        let eight = Partition::by_weight(&even, 0, 8);
        assert_eq!(*eight.owner.iter().max().unwrap(), 7);
    }

    #[test]
    fn a_subfield_weighs_what_its_direction_sees() {
        // A unit square facing +z: seen as its area times |cos| of each
        // direction to z.
        let quad = Primitive {
            object: 0,
            kind: PrimKind::Quad {
                origin: glam::Vec3::ZERO,
                edge_u: glam::Vec3::X,
                edge_v: glam::Vec3::Y,
            },
            flipped: false,
        };
        let dirs = DirectionSet::hemicube(4);
        let w = subfield_weights(&[quad], &[false], &dirs);
        let along = |k: usize| dirs.get(k).w.z.abs();
        let (most, least) = (0..dirs.len()).fold((0, 0), |(a, b), k| {
            (
                if along(k) > along(a) { k } else { a },
                if along(k) < along(b) { k } else { b },
            )
        });
        let ratio = w[most] as f32 / w[least] as f32;
        assert!(along(least) < 0.5, "{}", along(least));
        assert!(
            (ratio / (along(most) / along(least)) - 1.0).abs() < 0.01,
            "{} against {}",
            w[most],
            w[least]
        );
        // A specular square weighs more.
        assert!(subfield_weights(&[quad], &[true], &dirs)[most] > 2 * w[most]);
    }
}
