//! Mass and number densities by kernel summation (MODEL §2, Eqs. (3) and (34)).

use crate::geometry::SimBox;
use crate::kernel::{KernelKind, Prepared};
use crate::neighbour::{PairList, Shifts};
use crate::noise::{LANES, PairWords};
use crate::particles::Particles;
use crate::sweep::{PARTICLE_CHUNK, PairTerm, sweep_pairs};
use rayon::prelude::*;

/// Largest pair list for which the uniform-h density pass keeps one kernel value per pair
/// (16 M pairs, 128 MiB); above it the gather pass evaluates the kernel from both ends instead.
pub const MAX_BUFFERED_PAIRS: usize = 1 << 24;

/// W_p = W(r_p, h) of a pair at one uniform smoothing length, as a pair term of
/// [`sweep_pairs`]: culled (W = 0) at and beyond the support, the kernel on all lanes at once
/// ([`Prepared::w_lanes`]).
struct KernelTerm<'a> {
    pairs: &'a PairList,
    pos: &'a [[f64; 3]],
    shifts: Shifts,
    kp: Prepared,
}

/// r² of up to [`LANES`] pairs.
struct R2Batch([f64; LANES]);

impl Default for R2Batch {
    fn default() -> Self {
        Self([1.0; LANES])
    }
}

impl PairTerm for KernelTerm<'_> {
    type Batch = R2Batch;
    type Value = f64;

    #[inline(always)]
    fn gather(&self, p: usize, l: usize, batch: &mut R2Batch) -> bool {
        let pairs = self.pairs;
        let d = self.shifts.displacement(
            self.pos[pairs.i[p] as usize],
            self.pos[pairs.j[p] as usize],
            pairs.image[p],
        );
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        batch.0[l] = r2;
        r2 < self.kp.support2
    }

    #[inline(always)]
    fn evaluate(
        &self,
        b: &R2Batch,
        _: &[usize; LANES],
        _: usize,
        _: &mut PairWords,
    ) -> [f64; LANES] {
        self.kp.w_lanes(&b.0.map(f64::sqrt))
    }
}

/// Eq. (3) and (34): fill `ρ_i = Σ_j m_j W(r_ij, h_ij)` and `ν_i = Σ_j W(r_ij, h_i)`, self terms and
/// wall particles included, h_ij = (h_i + h_j)/2.
///
/// (Not m_i Σ_j W: in a mixed-mass region that is off by up to a factor 2, MODEL §2.)
///
/// Gather form: every particle walks its incident pairs in increasing pair order and evaluates
/// each pair's kernel itself, so nothing is stored per pair, each particle writes only its own
/// sums, and the summation order (self term, then the pairs in order) is a property of the pair
/// list alone — the same for any thread count.
pub fn compute_densities(
    particles: &mut Particles,
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
) {
    let mut scratch = DensityScratch::default();
    let all = particles.len();
    densities(
        &mut scratch,
        particles,
        all,
        pairs,
        sim_box,
        kernel,
        MAX_BUFFERED_PAIRS,
    );
}

/// The buffers of the density pass, kept between steps so that a step does not allocate.
#[derive(Debug, Clone, Default)]
pub struct DensityScratch {
    /// W of each pair (the one-smoothing-length path).
    pair_w: Vec<f64>,
    /// W(r, h_ij), W(r, h_i), W(r, h_j) of each pair (the variable-h path).
    pair_w3: Vec<Terms3>,
}

/// [`compute_densities`] with its buffers in `scratch` (no allocation once they have grown to
/// the pair list's length), for the first `owned` particles only: a decomposed run's ghosts
/// (stored after them, their pairs incomplete) get theirs from their owners, and the others keep
/// their values until then.
pub fn compute_densities_with(
    scratch: &mut DensityScratch,
    particles: &mut Particles,
    owned: usize,
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
) {
    densities(
        scratch,
        particles,
        owned,
        pairs,
        sim_box,
        kernel,
        MAX_BUFFERED_PAIRS,
    );
}

/// Three kernel terms of one pair; a culled pair's are −0, the exact identity of IEEE addition,
/// so that a sum over a particle's pairs has the bits of one that skips them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms3(pub [f64; 3]);

impl Default for Terms3 {
    fn default() -> Self {
        Self([-0.0; 3])
    }
}

/// Which function g(r, h) of the kernel a [`MixedKernelTerm`] evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum KernelQuantity {
    /// W(r, h) (the density sums, Eqs. (3), (34)).
    W,
    /// ∂W(r, h)/∂h (grad-h's Λ and ∂ν/∂h).
    DwDh,
}

/// The three kernel terms of a pair where h varies, [c_ij g(r, h_ij), g(r, h_i), g(r, h_j)]
/// (g = W or ∂W/∂h, h_ij = (h_i + h_j)/2, c_ij = `factor(i, j)`), as a pair term of
/// [`sweep_pairs`]: culled beyond 2 max(h_i, h_j), where every kernel term vanishes. With
/// `factor` = 1 the first term is g(r, h_ij) itself (1 · x = x exactly).
pub(crate) struct MixedKernelTerm<'a, F> {
    pub(crate) pairs: &'a PairList,
    pub(crate) pos: &'a [[f64; 3]],
    pub(crate) h: &'a [f64],
    pub(crate) sim_box: &'a SimBox,
    pub(crate) kernel: KernelKind,
    pub(crate) quantity: KernelQuantity,
    pub(crate) factor: F,
}

/// The inputs of up to [`LANES`] pairs of [`MixedKernelTerm`].
pub(crate) struct MixedBatch {
    r2: [f64; LANES],
    c: [f64; LANES],
    h_ij: [f64; LANES],
    h_i: [f64; LANES],
    h_j: [f64; LANES],
}

impl Default for MixedBatch {
    fn default() -> Self {
        Self {
            r2: [1.0; LANES],
            c: [0.0; LANES],
            h_ij: [1.0; LANES],
            h_i: [1.0; LANES],
            h_j: [1.0; LANES],
        }
    }
}

impl<F: Fn(usize, usize) -> f64 + Sync> PairTerm for MixedKernelTerm<'_, F> {
    type Batch = MixedBatch;
    type Value = Terms3;

    #[inline(always)]
    fn gather(&self, p: usize, l: usize, b: &mut MixedBatch) -> bool {
        let (i, j) = (self.pairs.i[p] as usize, self.pairs.j[p] as usize);
        let d = self.pairs.displacement(p, self.pos, self.sim_box);
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let (hi, hj) = (self.h[i], self.h[j]);
        let reach = self.kernel.support(hi.max(hj));
        if r2 >= reach * reach {
            return false;
        }
        b.r2[l] = r2;
        b.c[l] = (self.factor)(i, j);
        // h_ij with the pair's own i and j (= h_i exactly where h_i = h_j).
        b.h_ij[l] = 0.5 * (hi + hj);
        (b.h_i[l], b.h_j[l]) = (hi, hj);
        true
    }

    #[inline(always)]
    fn evaluate(
        &self,
        b: &MixedBatch,
        _: &[usize; LANES],
        _: usize,
        _: &mut PairWords,
    ) -> [Terms3; LANES] {
        let r: [f64; LANES] = std::array::from_fn(|l| b.r2[l].sqrt());
        let k = self.kernel;
        let g = |h: &[f64; LANES]| match self.quantity {
            KernelQuantity::W => k.w_lanes(&r, h),
            KernelQuantity::DwDh => k.dw_dh_lanes(&r, h),
        };
        let (g_ij, g_i, g_j) = (g(&b.h_ij), g(&b.h_i), g(&b.h_j));
        std::array::from_fn(|l| Terms3([b.c[l] * g_ij[l], g_i[l], g_j[l]]))
    }
}

/// [`compute_densities_with`] with the buffer limit as an argument (tests use 0).
fn densities(
    scratch: &mut DensityScratch,
    particles: &mut Particles,
    owned: usize,
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
    max_buffered: usize,
) {
    let n = particles.len();
    let (pos, mass, h) = (&particles.pos, &particles.mass, &particles.h);
    let inc = &pairs.incidence;
    // Each particle's two sums go straight to its own slots of ρ and ν.
    particles.rho.resize(n, 0.0);
    particles.nu.resize(n, 0.0);
    let owned = owned.min(n);
    let sums = particles.rho[..owned]
        .par_chunks_mut(PARTICLE_CHUNK)
        .zip(particles.nu[..owned].par_chunks_mut(PARTICLE_CHUNK))
        .enumerate();
    let uniform = h.first().filter(|&&h0| h.iter().all(|&x| x == h0));
    // The per-pair buffer of the uniform path costs 8 bytes a pair; for very large lists the
    // general path (same bits, no buffer) keeps the peak memory down.
    let buffer_ok = pairs.len() <= max_buffered;
    if let Some(&h0) = uniform.filter(|_| buffer_ok) {
        // One smoothing length: h_ij = h_i = h_j, so one kernel value W_p per pair serves both
        // ends and both sums. W_p is evaluated once per pair (in pair order, in parallel), then
        // each particle sums over its incident pairs exactly as the general path does (adding a
        // zero W beyond the support changes nothing), so the bits are the same.
        let kp = kernel.prepared(h0);
        let w0 = kp.w(0.0);
        let wp = &mut scratch.pair_w;
        wp.clear();
        wp.resize(pairs.len(), 0.0);
        let term = KernelTerm {
            pairs,
            pos,
            shifts: Shifts::new(sim_box),
            kp,
        };
        sweep_pairs(&term, wp.as_mut_slice());
        sums.for_each(|(c, (rho_c, nu_c))| {
            for k in 0..rho_c.len() {
                let a = c * PARTICLE_CHUNK + k;
                let (mut rho, mut nu) = (mass[a] * w0, w0);
                for &e in inc.of(a) {
                    let p = (e >> 1) as usize;
                    let b = if e & 1 == 0 { pairs.j[p] } else { pairs.i[p] } as usize;
                    let w = wp[p];
                    rho += mass[b] * w;
                    nu += w;
                }
                (rho_c[k], nu_c[k]) = (rho, nu);
            }
        });
        return;
    }
    if let Some(&h0) = uniform {
        // Uniform h, list too large for the buffer: each end evaluates the kernel itself.
        let kp = kernel.prepared(h0);
        let w0 = kp.w(0.0);
        let shifts = Shifts::new(sim_box);
        sums.for_each(|(c, (rho_c, nu_c))| {
            for k in 0..rho_c.len() {
                let a = c * PARTICLE_CHUNK + k;
                let pa = pos[a];
                let (mut rho, mut nu) = (mass[a] * w0, w0);
                for &e in inc.of(a) {
                    let p = (e >> 1) as usize;
                    let s = pairs.image[p];
                    // From the j end, −r_ij: pos_j − pos_i + s∘L, the exact negative of
                    // r_ij (IEEE subtraction is antisymmetric), so r² has the same bits.
                    let (b, s) = if e & 1 == 0 {
                        (pairs.j[p] as usize, s)
                    } else {
                        (pairs.i[p] as usize, [-s[0], -s[1], -s[2]])
                    };
                    let d = shifts.displacement(pa, pos[b], s);
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    if r2 >= kp.support2 {
                        continue;
                    }
                    let w = kp.w(r2.sqrt());
                    rho += mass[b] * w;
                    nu += w;
                }
                (rho_c[k], nu_c[k]) = (rho, nu);
            }
        });
        return;
    }
    if buffer_ok {
        // Variable h: the three kernel values of a pair, W(r, h_ij), W(r, h_i) and W(r, h_j),
        // once per pair (in parallel, in pair order), then each particle sums its incident pairs
        // as the general path below does. A pair beyond the reach gets −0, the exact identity of
        // IEEE addition, where the general path skips it; every other term is the same
        // expression of the same inputs (r_ij is the pair's own from either end), so the bits
        // are the same.
        let terms = &mut scratch.pair_w3;
        terms.clear();
        terms.resize(pairs.len(), Terms3::default());
        let term = MixedKernelTerm {
            pairs,
            pos,
            h,
            sim_box,
            kernel,
            quantity: KernelQuantity::W,
            factor: |_, _| 1.0,
        };
        sweep_pairs(&term, terms.as_mut_slice());
        let terms: &[Terms3] = terms;
        sums.for_each(|(c, (rho_c, nu_c))| {
            for k in 0..rho_c.len() {
                let a = c * PARTICLE_CHUNK + k;
                let w0 = kernel.w(0.0, h[a]);
                let (mut rho, mut nu) = (mass[a] * w0, w0);
                for &e in inc.of(a) {
                    let p = (e >> 1) as usize;
                    let t = &terms[p].0;
                    let (b, w_a) = if e & 1 == 0 {
                        (pairs.j[p] as usize, t[1])
                    } else {
                        (pairs.i[p] as usize, t[2])
                    };
                    rho += mass[b] * t[0];
                    nu += w_a;
                }
                (rho_c[k], nu_c[k]) = (rho, nu);
            }
        });
        return;
    }
    sums.for_each(|(c, (rho_c, nu_c))| {
        for k in 0..rho_c.len() {
            let a = c * PARTICLE_CHUNK + k;
            let ha = h[a];
            let w0 = kernel.w(0.0, ha);
            let (mut rho, mut nu) = (mass[a] * w0, w0);
            for &e in inc.of(a) {
                let p = (e >> 1) as usize;
                let (i, j) = (pairs.i[p] as usize, pairs.j[p] as usize);
                let b = if e & 1 == 0 { j } else { i };
                let d = pairs.displacement(p, pos, sim_box);
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let hb = h[b];
                // h_ij as (h_i + h_j)/2 with the pair's own i and j (the same bits from both
                // ends); W = 0 at and beyond the support 2 max(h_i, h_j).
                let hij = 0.5 * (h[i] + h[j]);
                let reach = kernel.support(ha.max(hb));
                if r2 >= reach * reach {
                    continue;
                }
                let r = r2.sqrt();
                if ha == hb {
                    // h_ij = h_a exactly: one kernel value serves both sums.
                    let w = kernel.w(r, ha);
                    rho += mass[b] * w;
                    nu += w;
                } else {
                    rho += mass[b] * kernel.w(r, hij);
                    nu += kernel.w(r, ha);
                }
            }
            (rho_c[k], nu_c[k]) = (rho, nu);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbour::build_pairs;

    #[test]
    fn density_paths_give_the_same_bits() {
        // The buffered uniform-h pass, the unbuffered uniform-h pass and the general pass agree
        // bit for bit (a jittered lattice, so that distances vary).
        let (mut ps, sim_box) = lattice(6, 5.0, 100.0);
        for (i, r) in ps.pos.iter_mut().enumerate() {
            for (k, x) in r.iter_mut().enumerate() {
                *x += 0.37 * (((i * 7 + k * 13) % 11) as f64 / 11.0 - 0.5);
            }
        }
        let kernel = KernelKind::CubicSpline;
        let cut: Vec<f64> = ps.h.iter().map(|&h| kernel.support(h) + 1.0).collect();
        let pairs = build_pairs(&ps.pos, &cut, &sim_box).unwrap();
        compute_densities(&mut ps, &pairs, &sim_box, kernel);
        let buffered = (ps.rho.clone(), ps.nu.clone());
        let all = ps.len();
        densities(
            &mut DensityScratch::default(),
            &mut ps,
            all,
            &pairs,
            &sim_box,
            kernel,
            0,
        );
        assert_eq!(ps.rho, buffered.0);
        assert_eq!(ps.nu, buffered.1);
    }

    #[test]
    fn the_buffered_variable_h_pass_gives_the_general_pass_bits() {
        // Mixed smoothing lengths (pairs with h_i = h_j and h_i ≠ h_j, some beyond the reach),
        // every kernel: the per-pair buffer and the per-end general pass agree bit for bit.
        for kernel in KernelKind::ALL {
            let (mut ps, sim_box) = lattice(6, 5.0, 100.0);
            for (i, r) in ps.pos.iter_mut().enumerate() {
                for (k, x) in r.iter_mut().enumerate() {
                    *x += 0.9 * (((i * 7 + k * 13) % 11) as f64 / 11.0 - 0.5);
                }
            }
            for (i, h) in ps.h.iter_mut().enumerate() {
                *h = [3.0, 3.0, 3.4, 4.1][i % 4];
            }
            let cut: Vec<f64> = ps.h.iter().map(|&h| kernel.support(h) + 1.0).collect();
            let pairs = build_pairs(&ps.pos, &cut, &sim_box).unwrap();
            let all = ps.len();
            let mut scratch = DensityScratch::default();
            densities(
                &mut scratch,
                &mut ps,
                all,
                &pairs,
                &sim_box,
                kernel,
                usize::MAX,
            );
            assert_eq!(
                scratch.pair_w3.len(),
                pairs.len(),
                "{kernel:?}: buffered path"
            );
            let buffered = (ps.rho.clone(), ps.nu.clone());
            let mut general = DensityScratch::default();
            densities(&mut general, &mut ps, all, &pairs, &sim_box, kernel, 0);
            assert!(general.pair_w3.is_empty());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&ps.rho), bits(&buffered.0), "{kernel:?}");
            assert_eq!(bits(&ps.nu), bits(&buffered.1), "{kernel:?}");
        }
    }

    use crate::particles::{Kind, NewParticle};

    /// Simple-cubic lattice of spacing a, mass m, h = 1.2 a in a periodic box of n³ cells.
    fn lattice(n: usize, a: f64, m: f64) -> (Particles, SimBox) {
        let mut ps = Particles::new();
        for iz in 0..n {
            for iy in 0..n {
                for ix in 0..n {
                    ps.push(NewParticle {
                        kind: Kind::Fluid,
                        pos: [
                            (ix as f64 + 0.5) * a,
                            (iy as f64 + 0.5) * a,
                            (iz as f64 + 0.5) * a,
                        ],
                        vel: [0.0; 3],
                        mass: m,
                        phi: 0.5,
                        h: 1.2 * a,
                        group: 0,
                    });
                }
            }
        }
        let l = n as f64 * a;
        (ps, SimBox::new([l; 3], [true; 3]))
    }

    #[test]
    fn lattice_density_is_close_to_mass_over_cell_volume() {
        // The paper's m = 100 case: a = 5, ρ = 100/125 = 0.8. SPH summation on a lattice with
        // h = 1.2a reproduces it to within the kernel's lattice-sum error: 0.08 % (cubic spline),
        // 0.54 % (Lucy), 1.75 % (Wendland C2).
        for kernel in KernelKind::ALL {
            let (mut ps, sim_box) = lattice(10, 5.0, 100.0);
            let cut: Vec<f64> = ps.h.iter().map(|&h| kernel.support(h)).collect();
            let pairs = build_pairs(&ps.pos, &cut, &sim_box).unwrap();
            compute_densities(&mut ps, &pairs, &sim_box, kernel);
            for &rho in &ps.rho {
                let tol = match kernel {
                    KernelKind::CubicSpline => 0.002,
                    KernelKind::Lucy => 0.007,
                    KernelKind::WendlandC2 => 0.02,
                };
                assert!((rho / 0.8 - 1.0).abs() < tol, "{kernel:?}: ρ = {rho}");
            }
            // ν ≈ 1/a³ likewise, and all particles are equivalent on the lattice.
            let nu0 = ps.nu[0];
            assert!((nu0 * 125.0 - 1.0).abs() < 0.02);
            assert!(ps.nu.iter().all(|&nu| (nu - nu0).abs() < 1e-12 * nu0));
        }
    }
}
