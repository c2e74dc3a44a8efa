//! The processes of an MPI job (`mpirun -np K vlf build ...`, the `mpi`
//! feature) as a [`Share`]: MPI is started here, pieces are exchanged with
//! `MPI_Allgatherv` (to every process) or `MPI_Alltoallv` (to each only
//! what is meant for it), and a failing process stops the whole job.
//!
//! Owns the MPI universe and the count of bytes exchanged; what is
//! exchanged, and in which order it is summed, is `propagate::share`'s.

use crate::propagate::Share;
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives};
use mpi::Count;
use std::cell::Cell;

/// This process's place in the MPI job; MPI is finalised when it is dropped.
pub struct Mpi {
    // Field order: the communicator goes before the universe finalises MPI.
    world: SimpleCommunicator,
    _universe: mpi::environment::Universe,
    /// Bytes this process received from the others so far.
    received: Cell<u64>,
}

/// Why MPI could not be used.
#[derive(Debug, thiserror::Error)]
pub enum MpiError {
    /// `MPI_Init` failed or was already called.
    #[error("MPI could not be initialised (or was already)")]
    Init,
}

/// At most this many bytes per process in one `MPI_Allgatherv` or
/// `MPI_Alltoallv` (their counts and displacements are 32-bit): larger
/// pieces go in rounds.
const ROUND_BYTES: u64 = 1 << 28;

impl Mpi {
    /// Starts MPI (a process started without `mpirun` is a job of one).
    pub fn init() -> Result<Self, MpiError> {
        let universe = mpi::initialize().ok_or(MpiError::Init)?;
        Ok(Mpi {
            world: universe.world(),
            _universe: universe,
            received: Cell::new(0),
        })
    }

    /// Bytes this process has received from the others so far.
    pub fn received_bytes(&self) -> u64 {
        self.received.get()
    }

    /// Waits until every process gets here.
    pub fn barrier(&self) {
        self.world.barrier();
    }

    /// Stops every process of the job with exit status `code` (after this
    /// process's unfinished files are removed): what a rank that fails does,
    /// so that no other rank waits for it forever.
    pub fn abort(&self, code: i32) -> ! {
        crate::atomic_write::remove_unfinished();
        self.world.abort(code)
    }

    /// The largest of every process's `value`.
    pub fn max_u64(&self, value: u64) -> u64 {
        let mut all = vec![0u64; self.ranks()];
        self.world.all_gather_into(&value, &mut all[..]);
        all.into_iter().max().unwrap_or(value)
    }
}

impl Share for Mpi {
    fn rank(&self) -> usize {
        self.world.rank().max(0) as usize
    }

    fn ranks(&self) -> usize {
        self.world.size().max(1) as usize
    }

    fn all_gather(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        let ranks = self.ranks();
        let mut lens = vec![0u64; ranks];
        self.world
            .all_gather_into(&(mine.len() as u64), &mut lens[..]);
        let mut out: Vec<Vec<u8>> = lens
            .iter()
            .map(|&l| Vec::with_capacity(l as usize))
            .collect();
        // The received buffer of one round must stay under i32::MAX too.
        let round = ROUND_BYTES.min(i32::MAX as u64 / ranks as u64).max(1);
        let rounds = lens.iter().map(|l| l.div_ceil(round)).max().unwrap_or(0);
        for r in 0..rounds {
            let from = r * round;
            let counts: Vec<Count> = lens
                .iter()
                .map(|&l| l.saturating_sub(from).min(round) as Count)
                .collect();
            let displs: Vec<Count> = counts
                .iter()
                .scan(0, |at, &c| {
                    let d = *at;
                    *at += c;
                    Some(d)
                })
                .collect();
            let total = counts.iter().map(|&c| c as usize).sum::<usize>();
            let mut buf = vec![0u8; total];
            let start = (from as usize).min(mine.len());
            let send = &mine[start..(start + round as usize).min(mine.len())];
            {
                let mut partition = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
                self.world.all_gather_varcount_into(send, &mut partition);
            }
            for (p, piece) in out.iter_mut().enumerate() {
                let d = displs[p] as usize;
                piece.extend_from_slice(&buf[d..d + counts[p] as usize]);
            }
        }
        let me = self.rank();
        let others: u64 = lens
            .iter()
            .enumerate()
            .filter(|&(p, _)| p != me)
            .map(|(_, &l)| l)
            .sum();
        self.received.set(self.received.get() + others);
        out
    }

    fn all_to_all(&self, to: &[Vec<u8>]) -> Vec<Vec<u8>> {
        let ranks = self.ranks();
        assert_eq!(to.len(), ranks, "one piece per process");
        let sent: Vec<u64> = to.iter().map(|p| p.len() as u64).collect();
        let mut lens = vec![0u64; ranks];
        self.world.all_to_all_into(&sent[..], &mut lens[..]);
        let mut out: Vec<Vec<u8>> = lens
            .iter()
            .map(|&l| Vec::with_capacity(l as usize))
            .collect();
        // Both buffers of one round must stay under i32::MAX.
        let round = ROUND_BYTES.min(i32::MAX as u64 / ranks as u64).max(1);
        // Every process takes part in every round: as many as the
        // longest piece any process sends needs.
        let longest = self.max_u64(sent.iter().max().copied().unwrap_or(0));
        for r in 0..longest.div_ceil(round) {
            let from = r * round;
            let part = |l: u64| l.saturating_sub(from).min(round) as Count;
            let send_counts: Vec<Count> = sent.iter().map(|&l| part(l)).collect();
            let recv_counts: Vec<Count> = lens.iter().map(|&l| part(l)).collect();
            let mut send: Vec<u8> = to
                .iter()
                .zip(&send_counts)
                .flat_map(|(p, &c)| &p[from as usize..from as usize + c as usize])
                .copied()
                .collect();
            let (send_displs, total) = displacements(&send_counts);
            let (recv_displs, recv_total) = displacements(&recv_counts);
            debug_assert_eq!(total, send.len());
            // Never two empty buffers: their dangling pointers are equal,
            // which OpenMPI refuses as a send buffer that is the receive one.
            send.push(0);
            let mut buf = vec![0u8; recv_total + 1];
            {
                let send = Partition::new(&send[..], &send_counts[..], &send_displs[..]);
                let mut recv = PartitionMut::new(&mut buf[..], &recv_counts[..], &recv_displs[..]);
                self.world.all_to_all_varcount_into(&send, &mut recv);
            }
            for (p, piece) in out.iter_mut().enumerate() {
                let d = recv_displs[p] as usize;
                piece.extend_from_slice(&buf[d..d + recv_counts[p] as usize]);
            }
        }
        let me = self.rank();
        let others: u64 = (0..ranks).filter(|&p| p != me).map(|p| lens[p]).sum();
        self.received.set(self.received.get() + others);
        out
    }
}

/// Each count's displacement in a buffer of the counts in order, and the total.
fn displacements(counts: &[Count]) -> (Vec<Count>, usize) {
    let mut at = 0;
    let displs = counts
        .iter()
        .map(|&c| {
            let d = at;
            at += c;
            d
        })
        .collect();
    (displs, at as usize)
}
