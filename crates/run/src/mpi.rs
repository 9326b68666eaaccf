//! The MPI transport of a distributed run (feature `mpi`, issue #18): [`MpiTransport`]
//! implements the engine's [`Transport`] over `MPI_COMM_WORLD` with the rsmpi bindings —
//! `MPI_Alltoall` of the byte counts then `MPI_Alltoallv` of the bytes for an exchange,
//! `MPI_Allreduce` (max) for the reductions.
//!
//! MPI is initialised with `MPI_THREAD_SERIALIZED`: the passes call the transport from the thread
//! that steps the simulation (never from the worker pool), one call at a time.

use mesomix_engine::comm::Transport;
use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Threading};
use std::sync::atomic::{AtomicU64, Ordering};

/// MPI could not be started.
#[derive(Debug, thiserror::Error)]
pub enum MpiError {
    /// `MPI_Init_thread` failed or MPI was initialised already.
    #[error("MPI could not be initialised (or was initialised twice in this process)")]
    Init,
    /// The MPI library cannot give the thread level the run needs.
    #[error("the MPI library offers thread level {0:?}; a run needs at least Serialized")]
    Threading(Threading),
}

/// A process's MPI session: keep it alive while the run lasts (dropping it finalises MPI).
pub struct MpiSession {
    _universe: mpi::environment::Universe,
}

impl std::fmt::Debug for MpiSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("MpiSession")
    }
}

/// This rank's view of `MPI_COMM_WORLD` as a [`Transport`], counting what it moves.
#[derive(Debug, Clone)]
pub struct MpiTransport {
    rank: usize,
    ranks: usize,
    counts: std::sync::Arc<Counts>,
}

/// What a transport has done so far (this rank).
#[derive(Debug, Default)]
struct Counts {
    exchanges: AtomicU64,
    bytes_sent: AtomicU64,
    nanos: AtomicU64,
}

/// [`MpiTransport::stats`]: this rank's exchanges so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExchangeStats {
    /// Collective exchanges (halo refreshes, migrations, ghost layers, gathers).
    pub exchanges: u64,
    /// Bytes this rank sent to other ranks (its own buffer not counted).
    pub bytes_sent: u64,
    /// Wall-clock seconds inside the exchanges (waiting for the slowest rank included).
    pub seconds: f64,
}

impl MpiTransport {
    /// Initialise MPI and return the session (to hold) and this rank's transport.
    pub fn init() -> Result<(MpiSession, Self), MpiError> {
        let (universe, level) =
            mpi::initialize_with_threading(Threading::Serialized).ok_or(MpiError::Init)?;
        if level < Threading::Serialized {
            return Err(MpiError::Threading(level));
        }
        let world = universe.world();
        let t = Self {
            rank: world.rank() as usize,
            ranks: world.size() as usize,
            counts: Default::default(),
        };
        Ok((
            MpiSession {
                _universe: universe,
            },
            t,
        ))
    }

    /// The exchanges this rank has made so far, their bytes and their time.
    pub fn stats(&self) -> ExchangeStats {
        ExchangeStats {
            exchanges: self.counts.exchanges.load(Ordering::Relaxed),
            bytes_sent: self.counts.bytes_sent.load(Ordering::Relaxed),
            seconds: self.counts.nanos.load(Ordering::Relaxed) as f64 * 1e-9,
        }
    }

    /// `MPI_COMM_WORLD`. A handle, not a resource: taken afresh at each call, so that the
    /// transport is `Send + Sync` (rsmpi's communicator is neither) without any `unsafe`.
    fn world(&self) -> SimpleCommunicator {
        SimpleCommunicator::world()
    }
}

/// Displacements of consecutive blocks of the given sizes.
fn displacements(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |at, &c| {
            let d = *at;
            *at += c;
            Some(d)
        })
        .collect()
}

impl Transport for MpiTransport {
    fn rank(&self) -> usize {
        self.rank
    }
    fn ranks(&self) -> usize {
        self.ranks
    }
    fn exchange(&self, send: &mut [Vec<u8>], recv: &mut [Vec<u8>]) {
        let t0 = std::time::Instant::now();
        let sent: usize = send
            .iter()
            .enumerate()
            .filter(|&(r, _)| r != self.rank)
            .map(|(_, b)| b.len())
            .sum();
        let world = self.world();
        let n = self.ranks;
        assert!(send.len() == n && recv.len() == n, "one buffer per rank");
        let send_counts: Vec<Count> = send
            .iter()
            .map(|b| Count::try_from(b.len()).expect("an exchange buffer under 2 GiB"))
            .collect();
        let mut recv_counts = vec![0 as Count; n];
        world.all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        // One byte past the data in each flat buffer: two empty vectors share one dangling
        // address, and Open MPI refuses a send buffer equal to the receive buffer.
        let mut flat_send: Vec<u8> = send.concat();
        flat_send.push(0);
        let total: usize = recv_counts.iter().map(|&c| c as usize).sum();
        let mut flat_recv = vec![0u8; total + 1];
        {
            let sp = Partition::new(
                &flat_send[..],
                &send_counts[..],
                displacements(&send_counts),
            );
            let rd = displacements(&recv_counts);
            let mut rp = PartitionMut::new(&mut flat_recv[..], &recv_counts[..], rd);
            world.all_to_all_varcount_into(&sp, &mut rp);
        }
        let mut at = 0;
        for (buf, &c) in recv.iter_mut().zip(&recv_counts) {
            buf.clear();
            buf.extend_from_slice(&flat_recv[at..at + c as usize]);
            at += c as usize;
        }
        let c = &self.counts;
        c.exchanges.fetch_add(1, Ordering::Relaxed);
        c.bytes_sent.fetch_add(sent as u64, Ordering::Relaxed);
        c.nanos
            .fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
    }
    fn max(&self, x: f64) -> f64 {
        let mut y = 0.0;
        self.world()
            .all_reduce_into(&x, &mut y, SystemOperation::max());
        y
    }
    fn any(&self, x: bool) -> bool {
        let mut y = 0i32;
        self.world()
            .all_reduce_into(&i32::from(x), &mut y, SystemOperation::max());
        y != 0
    }
}
