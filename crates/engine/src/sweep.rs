//! Deterministic pair sweeps: evaluate each pair once (in parallel, each pair writing only its own
//! slot), then reduce onto particles by walking every particle's incident pairs in increasing pair
//! order. The floating-point summation order is a property of the pair list alone, so results are
//! bit-identical for any thread count (ARCHITECTURE.md, invariant 2).

use crate::neighbour::Incidence;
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
