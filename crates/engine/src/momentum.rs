//! SDPD momentum equation: pressure, viscous and random pair forces (MODEL §5, Eqs. (23)–(29)).
//!
//! m_i dv_i/dt = Σ_j m_i m_j (p_i/ρ_i² + p_j/ρ_j²) F_ij r_ij
//!             − Σ_j V_i V_j F_ij [a v_ij + b e_ij (e_ij·v_ij)] + noise,
//! with a = 5η/3 − ζ, b = 5(ζ + η/3), V = m/ρ. The pair noise (momentum increment over Δt) is
//! N_ij = √(2 k_B T V_iV_jF_ij Δt) [√a ξ + (√(a+b) − √a)(e·ξ) e], ξ ~ N(0, 1₃), added to i and
//! subtracted from j — the same covariance 2k_BT V_iV_jF_ij(a1 + b ee)Δt as Eqs. (26)–(27) with 3
//! normals per pair. Every pair force is antisymmetric, so Σ m v is conserved to round-off.

use crate::geometry::{SimBox, V3};
use crate::kernel::KernelKind;
use crate::neighbour::{PairList, Shifts};
use crate::noise::{LANES, PairWords, Stream, oriented_pair_counter};
use crate::particles::Tag;
use crate::sweep::PAIR_CHUNK;
use rayon::prelude::*;

/// Viscous coefficients and temperature of the momentum equation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MomentumParams {
    /// a = 5η/3 − ζ.
    pub a: f64,
    /// b = 5(ζ + η/3).
    pub b: f64,
    /// k_B T.
    pub kt: f64,
}

impl MomentumParams {
    /// From shear viscosity η, bulk viscosity ζ and temperature (k_B = 1).
    pub fn new(shear: f64, bulk: f64, temperature: f64) -> Self {
        Self {
            a: 5.0 * shear / 3.0 - bulk,
            b: 5.0 * (bulk + shear / 3.0),
            kt: temperature,
        }
    }
}

/// Per-particle inputs of the force pass.
pub struct ForceInputs<'a> {
    /// Positions.
    pub pos: &'a [[f64; 3]],
    /// Velocities the viscous term sees (the predicted ṽ in Groot–Warren).
    pub vel: &'a [[f64; 3]],
    /// Masses.
    pub mass: &'a [f64],
    /// Mass densities.
    pub rho: &'a [f64],
    /// Pressures.
    pub p: &'a [f64],
    /// Smoothing lengths.
    pub h: &'a [f64],
    /// Tags (they key the pair noise: orientation to the smaller tag and the Philox counter).
    pub tag: &'a [Tag],
    /// Wall factors per pair (MODEL §6): the viscous velocity difference is multiplied by β and the
    /// noise by √β (`walls::PairBoundary::velocity`); `None` without walls.
    pub beta: Option<&'a [f64]>,
}

/// Pairs waiting for their noise in the force pass: up to [`LANES`] of them, structure of arrays.
#[derive(Default)]
struct Noisy {
    len: usize,
    /// Slot of the pair in its chunk.
    slot: [u32; LANES],
    /// e_ij, by component.
    e: [[f64; LANES]; 3],
    /// Noise amplitude ±√(β V_iV_jF_ij) √(2k_BTΔt)/Δt, oriented to the smaller tag.
    amp: [f64; LANES],
    /// Philox counters.
    counter: [u128; LANES],
}

/// Pair forces on particle i of every pair (j gets the negative), Eq. (23) with the random
/// force N_ij/Δt from `stream` (`None`: no noise, the large-mass limit); for fluid–wall pairs
/// Eq. (30): v_ij → β v_ij (the wall particle moves with the wall) and noise × √β.
///
/// With `coeff`, also c_ij = m_i m_j F_ij/(ρ_i ρ_j) of every pair (the solute pair constant,
/// `diffusion::SolutePairs::coeff`), from the same F.
#[allow(clippy::too_many_arguments)]
pub fn pair_forces(
    params: &MomentumParams,
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
    inp: &ForceInputs<'_>,
    noise: Option<(Stream, f64)>,
    out: &mut [V3],
    coeff: Option<&mut [f64]>,
) {
    let sqrt_a = params.a.max(0.0).sqrt();
    let sqrt_ab = (params.a + params.b).max(0.0).sqrt();
    let want_coeff = coeff.is_some();
    let shifts = Shifts::new(sim_box);
    // Per particle: p/ρ² and the volume V = m/ρ.
    let (p_rho2, vol): (Vec<f64>, Vec<f64>) = (0..inp.p.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| {
            let rho = inp.rho[i];
            (inp.p[i] / (rho * rho), inp.mass[i] / rho)
        })
        .unzip();
    // √(2 k_B T Δt)/Δt: the noise amplitude is √(β V_iV_jF_ij) times this.
    let noise_scale = noise.map_or(0.0, |(_, dt)| (2.0 * params.kt * dt).sqrt() / dt);
    // One smoothing length everywhere (no multiscale): h_ij = h, normalisations once.
    let uniform = inp
        .h
        .first()
        .filter(|&&h0| inp.h.iter().all(|&x| x == h0))
        .map(|&h0| kernel.prepared(h0));
    let body = |c: usize, chunk: &mut [V3], cchunk: &mut [f64]| {
        // Pairs of the chunk waiting for their noise (structure of arrays: slot, e, amplitude and
        // the counters), drawn [`LANES`] streams at a time.
        let mut noisy = Noisy::default();
        let mut words = PairWords::default();
        let mut flush = |chunk: &mut [V3], noisy: &mut Noisy| {
            let n = noisy.len;
            noisy.len = 0;
            let Some((stream, _)) = noise.filter(|_| n > 0) else {
                return;
            };
            words.fill(&stream, &noisy.counter[..n], 2);
            let xi = words.normals::<3>(n);
            // N_ij/Δt = amp [√a ξ + (√(a+b) − √a)(e·ξ) e], all lanes at once, then added to the
            // pairs' slots.
            let mut dn = [[0.0f64; LANES]; 3];
            for l in 0..LANES {
                let e = [noisy.e[0][l], noisy.e[1][l], noisy.e[2][l]];
                let ex = e[0] * xi[0][l] + e[1] * xi[1][l] + e[2] * xi[2][l];
                for x in 0..3 {
                    dn[x][l] = noisy.amp[l] * (sqrt_a * xi[x][l] + (sqrt_ab - sqrt_a) * ex * e[x]);
                }
            }
            for l in 0..n {
                let force = &mut chunk[noisy.slot[l] as usize].0;
                for x in 0..3 {
                    force[x] += dn[x][l];
                }
            }
        };
        for k in 0..chunk.len() {
            let p = c * PAIR_CHUNK + k;
            let (i, j) = (pairs.i[p] as usize, pairs.j[p] as usize);
            let d = shifts.displacement(inp.pos[i], inp.pos[j], pairs.image[p]);
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let (hij, support2) = match uniform {
                Some(kp) => (kp.h, kp.support2),
                None => {
                    let hij = 0.5 * (inp.h[i] + inp.h[j]);
                    (hij, kernel.support(hij).powi(2))
                }
            };
            if r2 >= support2 {
                // F = 0 at and beyond the support.
                chunk[k] = V3::default();
                if want_coeff {
                    cchunk[k] = 0.0;
                }
                continue;
            }
            let r = r2.sqrt();
            let inv_r = 1.0 / r;
            let f = match uniform {
                Some(kp) => kp.f_recip(r, inv_r),
                None => kernel.f(r, hij),
            };
            let (ri, rj) = (inp.rho[i], inp.rho[j]);
            if want_coeff {
                cchunk[k] = inp.mass[i] * inp.mass[j] * f / (ri * rj);
            }
            if f == 0.0 || r == 0.0 {
                chunk[k] = V3::default();
                continue;
            }
            let e = [d[0] * inv_r, d[1] * inv_r, d[2] * inv_r];
            let beta = inp.beta.map_or(1.0, |b| b[p]);
            let v = [
                beta * (inp.vel[i][0] - inp.vel[j][0]),
                beta * (inp.vel[i][1] - inp.vel[j][1]),
                beta * (inp.vel[i][2] - inp.vel[j][2]),
            ];
            let pres = inp.mass[i] * inp.mass[j] * (p_rho2[i] + p_rho2[j]) * f;
            let vvf = vol[i] * vol[j] * f;
            let ev = e[0] * v[0] + e[1] * v[1] + e[2] * v[2];
            let mut force = [0.0; 3];
            for x in 0..3 {
                force[x] = pres * d[x] - vvf * (params.a * v[x] + params.b * e[x] * ev);
            }
            chunk[k] = V3(force);
            if noise.is_some() && beta > 0.0 {
                let (orient, counter) =
                    oriented_pair_counter(inp.tag[i], inp.tag[j], pairs.image[p]);
                // Momentum increment over dt, as a force; oriented to the smaller tag.
                let amp = orient * (beta * vvf).sqrt() * noise_scale;
                let l = noisy.len;
                noisy.slot[l] = k as u32;
                for x in 0..3 {
                    noisy.e[x][l] = e[x];
                }
                noisy.amp[l] = amp;
                noisy.counter[l] = counter;
                noisy.len += 1;
                if noisy.len == LANES {
                    flush(chunk, &mut noisy);
                }
            }
        }
        flush(chunk, &mut noisy);
    };
    if let Some(coeff) = coeff {
        out.par_chunks_mut(PAIR_CHUNK)
            .zip(coeff.par_chunks_mut(PAIR_CHUNK))
            .enumerate()
            .for_each(|(c, (chunk, cc))| body(c, chunk, cc));
    } else {
        out.par_chunks_mut(PAIR_CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| body(c, chunk, &mut []));
    }
}
