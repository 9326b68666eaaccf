//! The communication seam of a distributed run (issue #18): the points of a step where a pass
//! needs values of particles that another rank owns (a halo exchange onto the ghosts) or a
//! decision that every rank must share (a global reduction). The passes call a [`Comm`] there;
//! a single process is one rank that owns every particle, and [`SingleProcess`] does nothing and
//! hands back its inputs, so the calls cost a virtual call per step.
//!
//! Reductions that decide (rebuild or not, stop or not) use only maxima and "any": both are exact
//! and independent of the order in which ranks combine, so a decomposition cannot change them.

use crate::particles::Particles;

/// The values a halo exchange refreshes on the ghosts, named after the point of the step
/// (ARCHITECTURE.md, the pass table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Halo {
    /// After the drift and the wall guard: r, h and the predictions ṽ, φ̃ (the ghosts of the
    /// coming force evaluation).
    Drifted,
    /// After the density pass: ρ and ν (the pressures, the pair forces and grad-h read them).
    Densities,
    /// Before the operator-split solute step: φ (with ρ from [`Halo::Densities`]).
    Solute,
}

/// What a pass asks of the other ranks.
pub trait Comm: Send + Sync + std::fmt::Debug {
    /// This rank's number (0-based).
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn ranks(&self) -> usize;
    /// The largest `x` over all ranks.
    fn max(&self, x: f64) -> f64;
    /// Whether any rank has `x` set.
    fn any(&self, x: bool) -> bool;
    /// Refresh the ghosts' `halo` values from their owners (the owned particles unchanged).
    fn halo(&self, halo: Halo, particles: &mut Particles);
    /// Whether this rank owns a particle at `pos` (a position of the box, wrapped or not): at the
    /// start, each rank makes only the lattice sites it owns. One process owns everything.
    fn owns(&self, pos: [f64; 3]) -> bool {
        let _ = pos;
        true
    }
    /// At the start of a run, from the initial particles this rank made (all, or those it
    /// [`owns`](Comm::owns)): keep the particles this rank owns and make its ghosts.
    fn start(&self, particles: &mut Particles) {
        let _ = particles;
    }
    /// At a list build, with positions wrapped: move the owned particles that left this rank's
    /// subdomain to their owners and make the ghosts afresh. The particles' storage after it:
    /// owned first, then ghosts.
    fn redistribute(&self, particles: &mut Particles) {
        let _ = particles;
    }
    /// The store now holds this rank's owned particles only (a split/merge step replaced them,
    /// ghosts dropped): a list build follows, which makes the ghosts again.
    fn replaced(&self, particles: &Particles) {
        let _ = particles;
    }
    /// How many of the stored particles this rank owns (stored first; the rest are ghosts).
    /// `None`: all of them (one process).
    fn owned(&self) -> Option<usize> {
        None
    }
    /// The smallest `x` over all ranks (exact in any order).
    fn min_u64(&self, x: u64) -> u64 {
        x
    }
    /// The sum of `x` over all ranks (exact: integers).
    fn sum_u64(&self, x: u64) -> u64 {
        x
    }
    /// Refresh the ghosts' entries of the per-particle array `values` (indexed like the store)
    /// from their owners' entries (grad-h's ψ, a pass's own sums). One process: nothing.
    /// Collective.
    fn halo_values(&self, values: &mut [f64]) {
        let _ = values;
    }
    /// The ghost width of a decomposed run (`None`: one process, no ghosts): a list cutoff
    /// beyond it would miss partners.
    fn ghost_width(&self) -> Option<f64> {
        None
    }
    /// Replace every rank's `tally` with the slot-wise sum of the tallies of all ranks (exact:
    /// integers; see `crate::exact`). Every rank lays its tally out the same way. One process:
    /// nothing. Collective.
    fn sum_tally(&self, tally: &mut crate::exact::Tally) {
        let _ = tally;
    }
    /// Every rank's `bytes`, in rank order, on rank 0 (`Some` there, `None` on the others):
    /// what the outputs of a run are written from. Collective.
    fn gather(&self, bytes: Vec<u8>) -> Option<Vec<Vec<u8>>> {
        Some(vec![bytes])
    }
    /// Every rank's `bytes`, in rank order, on every rank (small messages: an error's text).
    /// Collective.
    fn all_gather(&self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
        vec![bytes]
    }
}

/// One process owning every particle: no ghosts, reductions are the identity.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SingleProcess;

impl Comm for SingleProcess {
    fn rank(&self) -> usize {
        0
    }
    fn ranks(&self) -> usize {
        1
    }
    fn max(&self, x: f64) -> f64 {
        x
    }
    fn any(&self, x: bool) -> bool {
        x
    }
    fn halo(&self, _: Halo, _: &mut Particles) {}
}

/// Moving bytes between the ranks of a distributed run: all a decomposed run asks of MPI. A
/// rank's buffers are opaque here (packed particle records, `Particles::pack`); who sends what to
/// whom is decided by the decomposition (`crate::domain`), the same for every transport.
///
/// [`ThreadTransport`] runs the ranks as threads of one process (the tests of the decomposition
/// need no MPI); the `mesomix-mpi` crate implements it over MPI.
pub trait Transport: Send + Sync + std::fmt::Debug {
    /// This rank's number (0-based).
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn ranks(&self) -> usize;
    /// Every rank sends `send[r]` to rank `r` (its own entry included) and receives what rank
    /// `q` sent it in `recv[q]`; both slices have one buffer per rank. Collective: every rank
    /// calls it, in the same order. The send buffers are left empty or as they were.
    fn exchange(&self, send: &mut [Vec<u8>], recv: &mut [Vec<u8>]);
    /// The largest `x` over all ranks (collective).
    fn max(&self, x: f64) -> f64;
    /// Whether any rank has `x` set (collective).
    fn any(&self, x: bool) -> bool;
    /// Every rank's `x`, in rank order (collective): one exchange of eight bytes to each rank.
    fn gather_u64(&self, x: u64) -> Vec<u64> {
        let n = self.ranks();
        let mut send: Vec<Vec<u8>> = (0..n).map(|_| x.to_le_bytes().to_vec()).collect();
        let mut recv = vec![Vec::new(); n];
        self.exchange(&mut send, &mut recv);
        recv.iter()
            .map(|b| u64::from_le_bytes(b[..8].try_into().expect("eight bytes from every rank")))
            .collect()
    }
}

/// One rank of a group of ranks that are threads of one process, exchanging through shared
/// mailboxes and a barrier. [`ThreadTransport::group`] makes the group; each thread takes one.
#[derive(Debug)]
pub struct ThreadTransport {
    rank: usize,
    shared: std::sync::Arc<Shared>,
}

/// The mailboxes of a [`ThreadTransport`] group: slot `from × ranks + to`.
#[derive(Debug)]
struct Shared {
    ranks: usize,
    slots: std::sync::Mutex<Vec<Vec<u8>>>,
    values: std::sync::Mutex<Vec<f64>>,
    barrier: std::sync::Barrier,
}

impl ThreadTransport {
    /// A group of `ranks` transports, rank `r` at index `r`.
    pub fn group(ranks: usize) -> Vec<Self> {
        let shared = std::sync::Arc::new(Shared {
            ranks,
            slots: std::sync::Mutex::new(vec![Vec::new(); ranks * ranks]),
            values: std::sync::Mutex::new(vec![0.0; ranks]),
            barrier: std::sync::Barrier::new(ranks),
        });
        (0..ranks)
            .map(|rank| Self {
                rank,
                shared: shared.clone(),
            })
            .collect()
    }

    /// Every rank posts `x`; returns all ranks' values in rank order.
    fn all_values(&self, x: f64, fold: impl Fn(f64, f64) -> f64) -> f64 {
        let s = &*self.shared;
        s.values.lock().expect("no rank panics holding the lock")[self.rank] = x;
        s.barrier.wait();
        let v = s
            .values
            .lock()
            .expect("no rank panics holding the lock")
            .iter()
            .copied()
            .reduce(fold)
            .expect("a group has at least one rank");
        s.barrier.wait();
        v
    }
}

impl Transport for ThreadTransport {
    fn rank(&self) -> usize {
        self.rank
    }
    fn ranks(&self) -> usize {
        self.shared.ranks
    }
    fn exchange(&self, send: &mut [Vec<u8>], recv: &mut [Vec<u8>]) {
        let s = &*self.shared;
        let n = s.ranks;
        assert!(send.len() == n && recv.len() == n, "one buffer per rank");
        {
            let mut slots = s.slots.lock().expect("no rank panics holding the lock");
            for (to, buf) in send.iter_mut().enumerate() {
                std::mem::swap(&mut slots[self.rank * n + to], buf);
            }
        }
        s.barrier.wait();
        {
            let mut slots = s.slots.lock().expect("no rank panics holding the lock");
            for (from, buf) in recv.iter_mut().enumerate() {
                buf.clear();
                std::mem::swap(&mut slots[from * n + self.rank], buf);
            }
        }
        s.barrier.wait();
    }
    fn max(&self, x: f64) -> f64 {
        self.all_values(x, f64::max)
    }
    fn any(&self, x: bool) -> bool {
        self.all_values(if x { 1.0 } else { 0.0 }, f64::max) > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_ranks_exchange_every_buffer_and_reduce() {
        let n = 3;
        let got: Vec<_> = std::thread::scope(|s| {
            let hs: Vec<_> = ThreadTransport::group(n)
                .into_iter()
                .map(|t| {
                    s.spawn(move || {
                        let me = t.rank();
                        let mut send: Vec<Vec<u8>> =
                            (0..n).map(|to| vec![me as u8, to as u8]).collect();
                        let mut recv = vec![Vec::new(); n];
                        t.exchange(&mut send, &mut recv);
                        let m = t.max(me as f64 * 1.5);
                        let any = t.any(me == 1);
                        let none = t.any(false);
                        (recv, m, any, none)
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (me, (recv, m, any, none)) in got.into_iter().enumerate() {
            for (from, buf) in recv.iter().enumerate() {
                assert_eq!(buf, &vec![from as u8, me as u8]);
            }
            assert_eq!(m, 3.0);
            assert!(any && !none);
        }
    }
}
