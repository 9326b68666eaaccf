//! The grad-h pressure force of a variable smoothing length (beyond MODEL §2/§5; opt-in with
//! `smoothing.grad_h`).
//!
//! The pressure force of Eq. (23) is −∇U, U = Σ_k m_k e(ρ_k), only at fixed smoothing lengths.
//! With h_l = h_0 ν_l^(−1/3) (MODEL §2) the smoothing lengths follow the particles, and
//! dU/dt gains Σ_l Λ_l ḣ_l, which no force balances: the conservative dynamics then do not keep
//! E = Σ ½mv² + U (measured in docs/validation.md, "What heats the n = 3 coarsening zones").
//! With ρ_k = Σ_j m_j W(r_kj, h_kj), h_kj = (h_k + h_j)/2 and ν_l = Σ_j W(r_lj, h_l):
//!
//! - Λ_l = ½ m_l Σ_j m_j (e′_l + e′_j) ∂W(r_lj, h_lj)/∂h, e′ = p/ρ² (the self pair included);
//! - ḣ_l = −h_l/(3ν_lΩ_l) Σ_j ∇_lW(r_lj, h_l)·v_lj, Ω_l = 1 + (h_l/3ν_l) ∂ν_l/∂h_l;
//! - with ψ_l = Λ_l h_l/(3ν_lΩ_l), the pair force
//!   F_i += −Σ_j [ψ_i F(r_ij, h_i) + ψ_j F(r_ij, h_j)] r_ij   (F = −W′/r, MODEL §1)
//!
//! makes dE/dt = 0 for the continuous dynamics. It is antisymmetric and central: momentum and
//! angular momentum are kept. Wall particles keep their h (ψ = 0) but enter Λ through their ρ.
//! For a kernel W = h⁻³ f(r/h), ∂W/∂h = (r² F − 3W)/h.
//!
//! Determinism: Λ_l and ∂ν_l/∂h_l are gathered per particle over its incident pairs in pair order
//! (self term first), and the pair forces are added to each pair's own slot before the one
//! antisymmetric reduction of the step, so no sum depends on the thread count.

use rayon::prelude::*;

use crate::density::{KernelQuantity, MAX_BUFFERED_PAIRS, MixedKernelTerm, Terms3};
use crate::geometry::{SimBox, V3};
use crate::kernel::KernelKind;
use crate::neighbour::PairList;
use crate::noise::{LANES, PairWords};
use crate::particles::{Kind, Particles};
use crate::sweep::{Accumulate, PARTICLE_CHUNK, PairTerm, sweep_pairs};

/// r_ij and |r_ij| of pair `q` if it lies within 2 max(h_i, h_j), beyond which every kernel
/// term of this module vanishes.
#[inline(always)]
fn in_reach(
    ps: &Particles,
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
    q: usize,
) -> Option<([f64; 3], f64)> {
    let (i, j) = (pairs.i[q] as usize, pairs.j[q] as usize);
    let d = pairs.displacement(q, &ps.pos, sim_box);
    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let reach = kernel.support(ps.h[i].max(ps.h[j]));
    (r2 < reach * reach).then(|| (d, r2.sqrt()))
}

/// ψ_l of the module docs for every particle (0 for walls), from the densities, number
/// densities and pressures `p` of the current density pass.
pub fn psi(
    ps: &Particles,
    p: &[f64],
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
) -> Vec<f64> {
    let mut scratch = GradHScratch::default();
    psi_into(ps, p, pairs, sim_box, kernel, &mut scratch);
    scratch.psi
}

/// The buffers of the grad-h pass, kept between steps so that a step does not allocate.
#[derive(Debug, Clone, Default)]
pub struct GradHScratch {
    /// p/ρ² per particle.
    de: Vec<f64>,
    /// ψ per particle.
    psi: Vec<f64>,
    /// Per pair: ½ m_i m_j (e′_i + e′_j) ∂W(r, h_ij)/∂h, ∂W(r, h_i)/∂h, ∂W(r, h_j)/∂h.
    pair_terms: Vec<Terms3>,
}

/// [`psi`] into `scratch.psi`.
fn psi_into(
    ps: &Particles,
    p: &[f64],
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
    scratch: &mut GradHScratch,
) {
    psi_into_buffered_up_to(ps, p, pairs, sim_box, kernel, scratch, MAX_BUFFERED_PAIRS);
}

/// [`psi_into`] with the per-pair buffer used for lists up to `max_buffered` pairs (longer ones
/// evaluate each pair's terms from both ends instead; tests use 0).
fn psi_into_buffered_up_to(
    ps: &Particles,
    p: &[f64],
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
    scratch: &mut GradHScratch,
    max_buffered: usize,
) {
    let n = ps.len();
    let de = &mut scratch.de;
    de.clear();
    de.extend((0..n).map(|l| p[l] / (ps.rho[l] * ps.rho[l])));
    let de: &[f64] = de;
    let inc = &pairs.incidence;
    if pairs.len() <= max_buffered {
        // The three kernel terms of each pair once (in parallel, in pair order), then the same
        // per-particle sums as below, in the same order: a pair out of reach adds −0 (the exact
        // identity of IEEE addition) where the per-end loop skips it, every other term is the
        // same expression of the same inputs, so ψ has the same bits.
        let terms = &mut scratch.pair_terms;
        terms.clear();
        terms.resize(pairs.len(), Terms3::default());
        // Per pair: ½ m_i m_j (e′_i + e′_j) ∂W(r, h_ij)/∂h, ∂W(r, h_i)/∂h, ∂W(r, h_j)/∂h.
        let term = MixedKernelTerm {
            pairs,
            pos: &ps.pos,
            h: &ps.h,
            sim_box,
            kernel,
            quantity: KernelQuantity::DwDh,
            factor: |i: usize, j: usize| 0.5 * ps.mass[i] * ps.mass[j] * (de[i] + de[j]),
        };
        sweep_pairs(&term, terms.as_mut_slice());
        let terms: &[Terms3] = terms;
        gather_psi(ps, de, inc, kernel, &mut scratch.psi, |e| {
            let t = &terms[(e >> 1) as usize].0;
            Some((t[0], if e & 1 == 0 { t[1] } else { t[2] }))
        });
        return;
    }
    gather_psi(ps, de, inc, kernel, &mut scratch.psi, |e| {
        let q = (e >> 1) as usize;
        let (i, j) = (pairs.i[q] as usize, pairs.j[q] as usize);
        // Both terms vanish beyond 2 max(h_i, h_j) (h_ij and h_a are no larger).
        let (_, r) = in_reach(ps, pairs, sim_box, kernel, q)?;
        let hij = 0.5 * (ps.h[i] + ps.h[j]);
        let ha = if e & 1 == 0 { ps.h[i] } else { ps.h[j] };
        Some((
            0.5 * ps.mass[i] * ps.mass[j] * (de[i] + de[j]) * kernel.dw_dh(r, hij),
            kernel.dw_dh(r, ha),
        ))
    });
}

/// ψ of every fluid particle into `out` (0 for walls): Λ and ∂ν/∂h from the self term and, over
/// the particle's incident pairs in order, `terms(entry)` = (the pair's Λ term, its ∂ν/∂h term
/// for this end), `None` for a pair out of reach.
fn gather_psi(
    ps: &Particles,
    de: &[f64],
    inc: &crate::neighbour::Incidence,
    kernel: KernelKind,
    out: &mut Vec<f64>,
    terms: impl Fn(u32) -> Option<(f64, f64)> + Sync,
) {
    out.clear();
    out.resize(ps.len(), 0.0);
    out.par_chunks_mut(PARTICLE_CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            for (k, o) in chunk.iter_mut().enumerate() {
                let a = c * PARTICLE_CHUNK + k;
                if ps.kind[a] != Kind::Fluid {
                    continue;
                }
                let ha = ps.h[a];
                let self_term = kernel.dw_dh(0.0, ha);
                let (mut lambda, mut dnu) =
                    (ps.mass[a] * ps.mass[a] * de[a] * self_term, self_term);
                for &e in inc.of(a) {
                    if let Some((l, d)) = terms(e) {
                        lambda += l;
                        dnu += d;
                    }
                }
                *o = psi_of(lambda, dnu, ha, ps.nu[a]);
            }
        });
}

/// ψ_l = Λ_l h_l/(3ν_lΩ_l), Ω_l = 1 + (h_l/3ν_l) ∂ν_l/∂h_l (the module docs).
#[inline(always)]
fn psi_of(lambda: f64, dnu: f64, h: f64, nu: f64) -> f64 {
    let omega = 1.0 + h * dnu / (3.0 * nu);
    lambda * h / (3.0 * nu * omega)
}

/// ψ of every particle into `scratch` (what [`add_pair_forces`] reads; a decomposed run
/// refreshes the ghosts' from their owners between the two, [`GradHScratch::psi_mut`]).
pub fn prepare(
    ps: &Particles,
    p: &[f64],
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
    scratch: &mut GradHScratch,
) {
    psi_into(ps, p, pairs, sim_box, kernel, scratch);
}

impl GradHScratch {
    /// ψ per particle, as [`prepare`] made it (a ghost's sums are its owner's only after a halo:
    /// its own list lacks its ghost partners).
    pub fn psi_mut(&mut self) -> &mut [f64] {
        &mut self.psi
    }
}

/// Add the grad-h force of every pair (on its particle i; −it on j) to `pair_force`, the
/// per-pair forces that [`crate::sweep::reduce_antisymmetric`] sums into particle forces, with
/// the ψ of [`prepare`].
pub fn add_pair_forces(
    ps: &Particles,
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
    pair_force: &mut [V3],
    scratch: &GradHScratch,
) {
    let term = GradHTerm {
        ps,
        pairs,
        sim_box,
        kernel,
        psi: &scratch.psi,
    };
    sweep_pairs(&term, Accumulate(pair_force));
}

/// The grad-h pair force −[ψ_i F(r_ij, h_i) + ψ_j F(r_ij, h_j)] r_ij as a pair term of
/// [`sweep_pairs`] (added on top of the force of Eq. (23)).
struct GradHTerm<'a> {
    ps: &'a Particles,
    pairs: &'a PairList,
    sim_box: &'a SimBox,
    kernel: KernelKind,
    psi: &'a [f64],
}

/// The inputs of up to [`LANES`] pairs of the grad-h force.
struct GradHBatch {
    /// r_ij, by component.
    d: [[f64; LANES]; 3],
    r: [f64; LANES],
    h_i: [f64; LANES],
    h_j: [f64; LANES],
    psi_i: [f64; LANES],
    psi_j: [f64; LANES],
}

impl Default for GradHBatch {
    fn default() -> Self {
        Self {
            d: [[0.0; LANES]; 3],
            r: [1.0; LANES],
            h_i: [1.0; LANES],
            h_j: [1.0; LANES],
            psi_i: [0.0; LANES],
            psi_j: [0.0; LANES],
        }
    }
}

impl PairTerm for GradHTerm<'_> {
    type Batch = GradHBatch;
    type Value = V3;

    /// Cull pairs of two particles without ψ (walls) and beyond 2 max(h_i, h_j).
    #[inline(always)]
    fn gather(&self, q: usize, l: usize, b: &mut GradHBatch) -> bool {
        let (ps, pairs, psi) = (self.ps, self.pairs, self.psi);
        let (i, j) = (pairs.i[q] as usize, pairs.j[q] as usize);
        if psi[i] == 0.0 && psi[j] == 0.0 {
            return false;
        }
        let Some((d, r)) = in_reach(ps, pairs, self.sim_box, self.kernel, q) else {
            return false;
        };
        for (x, dx) in d.into_iter().enumerate() {
            b.d[x][l] = dx;
        }
        b.r[l] = r;
        (b.h_i[l], b.h_j[l]) = (ps.h[i], ps.h[j]);
        (b.psi_i[l], b.psi_j[l]) = (psi[i], psi[j]);
        true
    }

    #[inline(always)]
    fn evaluate(
        &self,
        b: &GradHBatch,
        _: &[usize; LANES],
        _: usize,
        _: &mut PairWords,
    ) -> [V3; LANES] {
        let (f_i, f_j) = (
            self.kernel.f_lanes(&b.r, &b.h_i),
            self.kernel.f_lanes(&b.r, &b.h_j),
        );
        std::array::from_fn(|l| {
            let c = -(b.psi_i[l] * f_i[l] + b.psi_j[l] * f_j[l]);
            V3([b.d[0][l] * c, b.d[1][l] * c, b.d[2][l] * c])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density::compute_densities;
    use crate::eos::{pressure, specific_energy};
    use crate::neighbour::build_pairs;
    use crate::noise::{Purpose, Stream, normals4};
    use crate::particles::NewParticle;
    use crate::spec::Eos;
    use crate::sweep::reduce_antisymmetric;

    const H0: f64 = 1.2;

    /// 24 particles of masses 100 and 300 scattered in a 20³ open box, all pairs listed.
    fn cluster() -> (Particles, PairList, SimBox) {
        let b = SimBox::new([20.0; 3], [false; 3]);
        let s = Stream::new(5, Purpose::Split, 0);
        let mut ps = Particles::new();
        for k in 0..24u64 {
            let w = normals4(s.particle_words(k, 0));
            ps.push(NewParticle {
                kind: Kind::Fluid,
                pos: std::array::from_fn(|a| 10.0 + 3.0 * w[a].clamp(-3.0, 3.0)),
                vel: [0.0; 3],
                mass: if k % 3 == 0 { 300.0 } else { 100.0 },
                phi: 0.5,
                h: 7.0,
                group: 0,
            });
        }
        let pairs = build_pairs(&ps.pos, &vec![40.0; ps.len()], &b).unwrap();
        (ps, pairs, b)
    }

    /// Densities with every h at the fixed point of h = h_0 ν(h)^(−1/3) (MODEL §2).
    fn settle(ps: &mut Particles, pairs: &PairList, b: &SimBox) {
        for _ in 0..200 {
            compute_densities(ps, pairs, b, KernelKind::CubicSpline);
            let mut change = 0.0f64;
            for i in 0..ps.len() {
                let h = H0 / ps.nu[i].cbrt();
                change = change.max((h - ps.h[i]).abs());
                ps.h[i] = h;
            }
            if change < 1e-15 {
                break;
            }
        }
        compute_densities(ps, pairs, b, KernelKind::CubicSpline);
    }

    fn energy(ps: &Particles, eos: &Eos) -> f64 {
        (0..ps.len())
            .map(|i| ps.mass[i] * specific_energy(eos, ps.rho[i]))
            .sum()
    }

    /// With h at its fixed point, the pressure force of Eq. (23) plus the grad-h force is −∇U
    /// (U = Σ m e(ρ) with h = h(r)), checked against central differences of U for every
    /// particle and axis; the pressure force alone is not (so the check can fail). Measured:
    /// worst error 3.3×10⁻⁶ of the largest component 5.4×10³ (the differences' own round-off;
    /// asserted 10⁻⁸ of it), the pressure force alone 1.8×10³ off.
    #[test]
    fn pressure_plus_grad_h_force_is_minus_the_gradient_of_the_energy() {
        let eos = Eos::default();
        let (mut ps, pairs, b) = cluster();
        settle(&mut ps, &pairs, &b);
        let p: Vec<f64> = ps.rho.iter().map(|&r| pressure(&eos, r)).collect();
        let mut pair_force = vec![V3::default(); pairs.len()];
        for (q, pfq) in pair_force.iter_mut().enumerate() {
            let (i, j) = (pairs.i[q] as usize, pairs.j[q] as usize);
            let d = pairs.displacement(q, &ps.pos, &b);
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let f = KernelKind::CubicSpline.f(r, 0.5 * (ps.h[i] + ps.h[j]));
            let c = ps.mass[i]
                * ps.mass[j]
                * (p[i] / (ps.rho[i] * ps.rho[i]) + p[j] / (ps.rho[j] * ps.rho[j]))
                * f;
            *pfq = V3(d.map(|x| c * x));
        }
        let mut pf = vec![V3::default(); ps.len()];
        reduce_antisymmetric(&pairs.incidence, &pair_force, &mut pf);
        let mut scratch = GradHScratch::default();
        prepare(&ps, &p, &pairs, &b, KernelKind::CubicSpline, &mut scratch);
        add_pair_forces(
            &ps,
            &pairs,
            &b,
            KernelKind::CubicSpline,
            &mut pair_force,
            &scratch,
        );
        let mut total = vec![V3::default(); ps.len()];
        reduce_antisymmetric(&pairs.incidence, &pair_force, &mut total);
        let eps = 1e-5;
        let (mut worst_total, mut worst_pressure, mut scale) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..ps.len() {
            for a in 0..3 {
                let mut u = [0.0; 2];
                for (k, sgn) in [1.0, -1.0].into_iter().enumerate() {
                    let mut moved = ps.clone();
                    moved.pos[i][a] += sgn * eps;
                    settle(&mut moved, &pairs, &b);
                    u[k] = energy(&moved, &eos);
                }
                let grad = -(u[0] - u[1]) / (2.0 * eps);
                worst_total = worst_total.max((total[i].0[a] - grad).abs());
                worst_pressure = worst_pressure.max((pf[i].0[a] - grad).abs());
                scale = scale.max(grad.abs());
            }
        }
        assert!(
            worst_total < 1e-8 * scale,
            "total: {worst_total} of {scale}"
        );
        assert!(
            worst_pressure > 1e-2 * scale,
            "pressure alone: {worst_pressure} of {scale}"
        );
    }

    /// ∂W/∂h against a central difference and against (r²F − 3W)/h, for every kernel, inside
    /// and outside the inner piece.
    #[test]
    fn the_buffered_psi_pass_gives_the_per_end_bits() {
        let eos = Eos::default();
        let (mut ps, pairs, b) = cluster();
        // Mixed smoothing lengths: pairs with h_i = h_j, with h_i ≠ h_j, and out of reach.
        for (i, h) in ps.h.iter_mut().enumerate() {
            *h = [3.0, 3.0, 4.0, 5.5][i % 4];
        }
        compute_densities(&mut ps, &pairs, &b, KernelKind::CubicSpline);
        let p: Vec<f64> = ps.rho.iter().map(|&r| pressure(&eos, r)).collect();
        for kernel in KernelKind::ALL {
            let mut buffered = GradHScratch::default();
            psi_into_buffered_up_to(&ps, &p, &pairs, &b, kernel, &mut buffered, usize::MAX);
            assert_eq!(buffered.pair_terms.len(), pairs.len());
            let mut per_end = GradHScratch::default();
            psi_into_buffered_up_to(&ps, &p, &pairs, &b, kernel, &mut per_end, 0);
            assert!(per_end.pair_terms.is_empty());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&buffered.psi), bits(&per_end.psi), "{kernel:?}");
            assert!(buffered.psi.iter().any(|&x| x != 0.0));
        }
    }

    #[test]
    fn dw_dh_is_the_derivative_of_the_kernel() {
        for kernel in KernelKind::ALL {
            for r in [0.0, 1.0, 3.0, 5.5, 6.0, 7.0, 9.0, 11.5, 12.5] {
                let (h, e) = (6.0, 1e-5);
                let fd = (kernel.w(r, h + e) - kernel.w(r, h - e)) / (2.0 * e);
                let x = kernel.dw_dh(r, h);
                let scale = kernel.w(0.0, h) / h;
                assert!(
                    (x - fd).abs() < 1e-7 * scale,
                    "{kernel:?} r = {r}: {x} vs {fd}"
                );
                let identity = (r * r * kernel.f(r, h) - 3.0 * kernel.w(r, h)) / h;
                assert!(
                    (x - identity).abs() < 1e-13 * scale,
                    "{kernel:?} r = {r}: {x} vs {identity}"
                );
            }
        }
    }
}
