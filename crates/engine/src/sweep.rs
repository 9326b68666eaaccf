//! Deterministic pair sweeps: evaluate each pair once (in parallel, each pair writing only its own
//! slot), then reduce onto particles by walking every particle's incident pairs in increasing pair
//! order. The floating-point summation order is a property of the pair list alone, so results are
//! bit-identical for any thread count (ARCHITECTURE.md, invariant 2).
//!
//! The pair side is one driver, [`sweep_pairs`] (HOOMD-blue's evaluator pattern): a pair term
//! ([`PairTerm`]) says what it gathers of one pair and what it computes from a lane batch of
//! pairs; the sweep owns the chunking, the culling, the batching into [`LANES`], the wide
//! instruction set ([`wide`]) and the write-back by slot into a [`PairSink`]. The particle side is
//! [`reduce_antisymmetric`] / [`reduce_pairwise`] (and the gathers of `density` and `grad_h`,
//! which sum per particle over its incident pairs in the same order).

use crate::neighbour::Incidence;
use crate::noise::{LANES, PairWords};
use crate::simd::{Lanes, wide};
use rayon::prelude::*;
use std::ops::{AddAssign, Neg};

/// Pairs per parallel task: big enough to amortise scheduling, small enough to balance.
pub const PAIR_CHUNK: usize = 4096;

/// Particles per parallel task of the gather passes (a particle carries ~30–80 pairs).
pub const PARTICLE_CHUNK: usize = 128;

/// Σ over a particle's incident `entries` of ±flux (+ if it is the pair's i): the net pair flux
/// into one particle, summed in increasing pair order.
#[inline]
pub fn net_flux(entries: &[u32], flux: &[f64]) -> f64 {
    let mut s = 0.0;
    for &e in entries {
        let v = flux[(e >> 1) as usize];
        s += if e & 1 == 0 { v } else { -v };
    }
    s
}

/// out[a] = Σ_{pairs p ∋ a} (+flux[p] if a is the pair's i, −flux[p] if it is j).
///
/// For antisymmetric pair quantities (solute fluxes, pair forces).
pub fn reduce_antisymmetric<T>(inc: &Incidence, flux: &[T], out: &mut [T])
where
    T: Copy + Default + AddAssign + Neg<Output = T> + Send + Sync,
{
    out.par_iter_mut().enumerate().for_each(|(a, o)| {
        let mut s = T::default();
        for &e in inc.of(a) {
            let v = flux[(e >> 1) as usize];
            if e & 1 == 0 {
                s += v;
            } else {
                s += -v;
            }
        }
        *o = s;
    });
}

/// out[a] = init[a] + Σ_{pairs p ∋ a} (to_i[p] if a is the pair's i, to_j[p] if it is j).
///
/// For pair quantities that differ between the two ends (density sums).
pub fn reduce_pairwise<T>(inc: &Incidence, to_i: &[T], to_j: &[T], out: &mut [T])
where
    T: Copy + AddAssign + Send + Sync,
{
    out.par_iter_mut().enumerate().for_each(|(a, o)| {
        let mut s = *o;
        for &e in inc.of(a) {
            let p = (e >> 1) as usize;
            s += if e & 1 == 0 { to_i[p] } else { to_j[p] };
        }
        *o = s;
    });
}

/// One pair term of [`sweep_pairs`]: what it reads of a pair and what it computes from a batch
/// of pairs. Adding a pair interaction means writing one of these (ARCHITECTURE.md, "How to add a
/// pair term").
pub trait PairTerm: Sync {
    /// The gathered inputs of up to [`LANES`] pairs, structure of arrays (`x[lane]`). `Default`
    /// fills the lanes with values that evaluate without fault (r² = 1, ρ = 1, …): a lane past a
    /// batch's length holds a default or an earlier pair's inputs, and its value is dropped.
    type Batch: Default;
    /// What one pair yields.
    type Value: Copy;
    /// Pair `p`'s inputs into lane `lane` of `batch`; `false` culls the pair (beyond the support,
    /// no interaction): it is not evaluated, and its slot gets the sink's [`PairSink::cull`].
    fn gather(&self, p: usize, lane: usize, batch: &mut Self::Batch) -> bool;
    /// The values of the first `n` lanes of `batch`, whose pairs are `pair[..n]`. Written as loops
    /// over all [`LANES`] lanes so that they vectorise; a lane's value must depend on its own
    /// pair alone (its noise on its own Philox counter, drawn through `words`), which is what
    /// makes the batching invisible in the bits.
    fn evaluate(
        &self,
        batch: &Self::Batch,
        pair: &[usize; LANES],
        n: usize,
        words: &mut PairWords,
    ) -> [Self::Value; LANES];
}

/// Where [`sweep_pairs`] puts each pair's value: one slot per pair, cut into chunks of
/// [`PAIR_CHUNK`] pairs that the threads fill independently.
pub trait PairSink<V>: Send {
    /// The slots of one chunk of pairs.
    type Chunk: Send;
    /// The number of pairs (slots).
    fn len(&self) -> usize;
    /// Whether there are no pairs.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The chunks of [`PAIR_CHUNK`] slots, in pair order.
    fn chunks(self) -> impl IndexedParallelIterator<Item = Self::Chunk>;
    /// Slot `k` of `chunk` takes the value `v`.
    fn put(chunk: &mut Self::Chunk, k: usize, v: V);
    /// Slot `k` of `chunk` belongs to a culled pair.
    fn cull(chunk: &mut Self::Chunk, k: usize);
}

/// A slice as a sink: each slot is overwritten, a culled pair's with `V::default()` (zero).
impl<'a, V: Copy + Default + Send> PairSink<V> for &'a mut [V] {
    type Chunk = &'a mut [V];
    fn len(&self) -> usize {
        <[V]>::len(self)
    }
    fn chunks(self) -> impl IndexedParallelIterator<Item = Self::Chunk> {
        self.par_chunks_mut(PAIR_CHUNK)
    }
    #[inline(always)]
    fn put(chunk: &mut Self::Chunk, k: usize, v: V) {
        chunk[k] = v;
    }
    #[inline(always)]
    fn cull(chunk: &mut Self::Chunk, k: usize) {
        chunk[k] = V::default();
    }
}

/// A slice as a sink that adds each value to what the slot holds (a second pair term on top of a
/// first); a culled pair's slot is left as it is.
pub struct Accumulate<'a, V>(pub &'a mut [V]);

impl<'a, V: Copy + AddAssign + Send> PairSink<V> for Accumulate<'a, V> {
    type Chunk = &'a mut [V];
    fn len(&self) -> usize {
        self.0.len()
    }
    fn chunks(self) -> impl IndexedParallelIterator<Item = Self::Chunk> {
        self.0.par_chunks_mut(PAIR_CHUNK)
    }
    #[inline(always)]
    fn put(chunk: &mut Self::Chunk, k: usize, v: V) {
        chunk[k] += v;
    }
    #[inline(always)]
    fn cull(_: &mut Self::Chunk, _: usize) {}
}

/// Evaluate `term` on every pair, writing pair p's value to slot p of `sink`.
///
/// Chunks of [`PAIR_CHUNK`] pairs run in parallel, each compiled for the widest instruction set
/// the CPU has ([`wide`]). A chunk walks its pairs in order: a culled pair goes to the sink at
/// once, the others wait in a batch of [`LANES`] that [`PairTerm::evaluate`] computes together.
/// Every slot depends on its pair alone, so neither the chunking, the batching nor the thread
/// count changes a bit.
pub fn sweep_pairs<T: PairTerm, S: PairSink<T::Value>>(term: &T, sink: S) {
    let n = sink.len();
    sink.chunks().enumerate().for_each(|(c, chunk)| {
        let p0 = c * PAIR_CHUNK;
        wide(Sweep::<T, S> {
            term,
            p0,
            len: PAIR_CHUNK.min(n - p0),
            chunk,
        });
    });
}

/// One chunk of [`sweep_pairs`] as lane work for [`wide`].
struct Sweep<'t, T: PairTerm, S: PairSink<T::Value>> {
    term: &'t T,
    p0: usize,
    len: usize,
    chunk: S::Chunk,
}

impl<T: PairTerm, S: PairSink<T::Value>> Lanes for Sweep<'_, T, S> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let Sweep {
            term,
            p0,
            len,
            mut chunk,
        } = self;
        let mut batch = T::Batch::default();
        let mut pair = [0usize; LANES];
        let mut words = PairWords::default();
        let mut n = 0;
        for k in 0..len {
            let p = p0 + k;
            // (n < LANES here; the mask lets the compiler drop the bounds checks.)
            let l = n & (LANES - 1);
            if !term.gather(p, l, &mut batch) {
                S::cull(&mut chunk, k);
                continue;
            }
            pair[l] = p;
            n += 1;
            if n == LANES {
                flush::<T, S>(term, &batch, &pair, n, &mut words, &mut chunk, p0);
                n = 0;
            }
        }
        if n > 0 {
            flush::<T, S>(term, &batch, &pair, n, &mut words, &mut chunk, p0);
        }
    }
}

/// Evaluate the `n` pairs waiting in `batch` and put their values in their slots.
#[inline(always)]
fn flush<T: PairTerm, S: PairSink<T::Value>>(
    term: &T,
    batch: &T::Batch,
    pair: &[usize; LANES],
    n: usize,
    words: &mut PairWords,
    chunk: &mut S::Chunk,
    p0: usize,
) {
    let values = term.evaluate(batch, pair, n, words);
    for l in 0..n {
        S::put(chunk, pair[l] - p0, values[l]);
    }
}
