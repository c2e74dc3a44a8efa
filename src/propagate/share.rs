//! How a cycle's work is shared between processes (MPI ranks): which
//! process gathers which directions, which subfields' specular pull and
//! which elements' sampled direct light, and how the pieces are completed
//! so that every process ends each cycle holding the whole unshot state.
//!
//! Owns only the split and the packing; the transport is behind [`Share`]
//! (`crate::share`, re-exported here)
//! (one process: [`Alone`], which exchanges nothing; MPI: `crate::propagate::distributed`).
//! Every piece is computed by exactly one process with the code a single
//! process runs, and pieces are summed in the single process's order or
//! exactly ([`super::exact`]), so the field has the same bytes for any
//! number of processes.

pub use crate::share::{exchange_words, gather_words, split_by_weight, Alone, Share};

/// Fills the pieces of `parts` this process does not own (`owner[i] !=
/// rank`) with their owners' values: piece `i` has `lens[i]` values. Every
/// process calls it with the same `owner` and `lens`.
pub fn complete<T: bytemuck::Pod>(
    share: &dyn Share,
    parts: &mut [Vec<T>],
    lens: &[usize],
    owner: &[usize],
) {
    if share.ranks() <= 1 {
        return;
    }
    let rank = share.rank();
    let mut mine = Vec::new();
    for (part, _) in parts.iter().zip(owner).filter(|(_, &o)| o == rank) {
        mine.extend_from_slice(bytemuck::cast_slice::<T, u8>(part));
    }
    let all = share.all_gather(&mine);
    let size = std::mem::size_of::<T>();
    let mut at = vec![0usize; all.len()];
    for (i, part) in parts.iter_mut().enumerate() {
        let o = owner[i];
        if o == rank || o >= all.len() {
            continue;
        }
        let bytes = lens[i] * size;
        let from = &all[o][at[o]..(at[o] + bytes).min(all[o].len())];
        at[o] += bytes;
        part.clear();
        part.resize(lens[i], T::zeroed());
        bytemuck::cast_slice_mut::<T, u8>(part)[..from.len()].copy_from_slice(from);
    }
}

/// The contiguous part of `0..count` process `rank` of `ranks` owns.
pub fn range_of(count: usize, rank: usize, ranks: usize) -> std::ops::Range<usize> {
    let ranks = ranks.max(1);
    count * rank / ranks..count * (rank + 1) / ranks
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;

    #[test]
    fn split_is_contiguous_balanced_and_leaves_no_rank_idle() {
        assert_eq!(split_by_weight(&[1, 1, 1, 1], 2), vec![0, 0, 1, 1]);
        assert_eq!(split_by_weight(&[1, 1, 1, 1], 3), vec![0, 1, 1, 2]);
        assert_eq!(split_by_weight(&[1, 1, 1, 1], 1), vec![0; 4]);
        assert_eq!(split_by_weight(&[9, 1, 1, 1], 2), vec![0, 1, 1, 1]);
        assert_eq!(split_by_weight(&[1, 1], 4), vec![0, 1]);
        let weights: Vec<u64> = (0..100).map(|i| (i * 7 % 13) as u64).collect();
        for ranks in 1..6 {
            let owner = split_by_weight(&weights, ranks);
            assert!(owner.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1));
            assert_eq!(*owner.last().unwrap(), ranks - 1);
            let total: u64 = weights.iter().sum();
            for r in 0..ranks {
                let w: u64 = (0..100)
                    .filter(|&i| owner[i] == r)
                    .map(|i| weights[i])
                    .sum();
                assert!(w <= total / ranks as u64 + 2 * 12, "{ranks}: {w}");
            }
        }
    }

    /// Processes simulated in one: each call of `all_gather` is answered
    /// from what every simulated process contributes in the same round.
    struct Simulated<'a> {
        rank: usize,
        rounds: &'a RefCell<Vec<Vec<Vec<u8>>>>,
        round: RefCell<usize>,
    }

    impl Share for Simulated<'_> {
        fn rank(&self) -> usize {
            self.rank
        }
        fn ranks(&self) -> usize {
            self.rounds.borrow()[0].len()
        }
        fn all_gather(&self, _mine: &[u8]) -> Vec<Vec<u8>> {
            let r = *self.round.borrow();
            *self.round.borrow_mut() += 1;
            self.rounds.borrow()[r].clone()
        }
        fn all_to_all(&self, _to: &[Vec<u8>]) -> Vec<Vec<u8>> {
            unreachable!("complete exchanges by all-gather alone")
        }
    }

    #[test]
    fn complete_fills_what_others_own_with_their_values() {
        let lens = [2, 0, 3, 1];
        let owner = [0, 0, 1, 1];
        let truth: Vec<Vec<u32>> = vec![vec![1, 2], vec![], vec![3, 4, 5], vec![6]];
        // What each process sends: its owned parts, in order.
        let sent: Vec<Vec<u8>> = (0..2)
            .map(|r| {
                (0..4)
                    .filter(|&i| owner[i] == r)
                    .flat_map(|i| bytemuck::cast_slice::<u32, u8>(&truth[i]).to_vec())
                    .collect()
            })
            .collect();
        let rounds = RefCell::new(vec![sent]);
        for rank in 0..2 {
            let share = Simulated {
                rank,
                rounds: &rounds,
                round: RefCell::new(0),
            };
            let mut parts: Vec<Vec<u32>> = (0..4)
                .map(|i| {
                    if owner[i] == rank {
                        truth[i].clone()
                    } else {
                        Vec::new()
                    }
                })
                .collect();
            complete(&share, &mut parts, &lens, &owner);
            assert_eq!(parts, truth, "rank {rank}");
        }
    }

    #[test]
    fn ranges_cover_everything_once() {
        for ranks in 1..5 {
            let mut all = Vec::new();
            for r in 0..ranks {
                all.extend(range_of(10, r, ranks));
            }
            assert_eq!(all, (0..10).collect::<Vec<_>>());
        }
    }
}
