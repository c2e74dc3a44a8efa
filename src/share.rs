//! The processes of a build (MPI ranks) as the field and the propagation
//! see them: the [`Share`] trait (one process: [`Alone`]; MPI:
//! `crate::propagate::distributed`), the contiguous split of weighted
//! pieces between them, and the exchange of 32-bit words (to every
//! process, or to each only what is meant for it).

/// What the propagation needs of a set of cooperating processes.
pub trait Share {
    /// This process's index, `0..ranks()`.
    fn rank(&self) -> usize;
    /// The number of processes.
    fn ranks(&self) -> usize;
    /// Every process's `mine`, indexed by process (called by all processes
    /// together, in the same order).
    fn all_gather(&self, mine: &[u8]) -> Vec<Vec<u8>>;
    /// Sends `to[p]` to process `p` (one entry per process) and returns
    /// what each process sent this one, indexed by sender: each process
    /// receives only what is meant for it (called by all processes
    /// together, in the same order).
    fn all_to_all(&self, to: &[Vec<u8>]) -> Vec<Vec<u8>>;
}

/// One process: owns every piece and exchanges nothing.
pub struct Alone;

impl Share for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn ranks(&self) -> usize {
        1
    }
    fn all_gather(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        vec![mine.to_vec()]
    }
    fn all_to_all(&self, to: &[Vec<u8>]) -> Vec<Vec<u8>> {
        vec![to.first().cloned().unwrap_or_default()]
    }
}

/// The owner of each of `weights.len()` pieces when `ranks` processes take
/// contiguous runs of them of about equal total weight (each process at
/// least one piece while there are pieces enough).
pub fn split_by_weight(weights: &[u64], ranks: usize) -> Vec<usize> {
    let ranks = ranks.max(1);
    let total = weights.iter().sum::<u64>().max(1) as u128;
    let mut owner = Vec::with_capacity(weights.len());
    let (mut before, mut rank) = (0u128, 0usize);
    for (i, &w) in weights.iter().enumerate() {
        // The rank whose share this piece's middle falls in; one step at a
        // time, so no rank is skipped, and sooner when the pieces left are
        // only enough for one per rank left.
        let target = ((2 * before + w as u128) * ranks as u128 / (2 * total)) as usize;
        let left = weights.len() - i;
        if i > 0 && rank + 1 < ranks && (target > rank || left <= ranks - 1 - rank) {
            rank += 1;
        }
        owner.push(rank);
        before += w as u128;
    }
    owner
}

/// Every process's `mine` as 32-bit words, indexed by process (called by
/// all processes together).
pub fn gather_words(share: &dyn Share, mine: &[u32]) -> Vec<Vec<u32>> {
    share
        .all_gather(&to_bytes(mine))
        .iter()
        .map(|b| to_words(b))
        .collect()
}

/// [`Share::all_to_all`] of 32-bit words: `to[p]` goes to process `p`;
/// what each process sent this one, indexed by sender.
pub fn exchange_words(share: &dyn Share, to: &[Vec<u32>]) -> Vec<Vec<u32>> {
    let bytes: Vec<Vec<u8>> = to.iter().map(|w| to_bytes(w)).collect();
    share
        .all_to_all(&bytes)
        .iter()
        .map(|b| to_words(b))
        .collect()
}

fn to_bytes(words: &[u32]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

fn to_words(bytes: &[u8]) -> Vec<u32> {
    bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}
