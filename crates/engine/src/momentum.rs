//! SDPD momentum equation: pressure, viscous and random pair forces (MODEL §5, Eqs. (23)–(29)).
//!
//! m_i dv_i/dt = Σ_j m_i m_j (p_i/ρ_i² + p_j/ρ_j²) F_ij r_ij
//!             − Σ_j V_i V_j F_ij [a v_ij + b e_ij (e_ij·v_ij)] + noise,
//! with a = 5η/3 − ζ, b = 5(ζ + η/3), V = m/ρ. The pair noise (momentum increment over Δt) is
//! N_ij = √(2 k_B T V_iV_jF_ij Δt) [√a ξ + (√(a+b) − √a)(e·ξ) e], ξ ~ N(0, 1₃), added to i and
//! subtracted from j — the same covariance 2k_BT V_iV_jF_ij(a1 + b ee)Δt as Eqs. (26)–(27) with 3
//! normals per pair. Every pair force is antisymmetric, so Σ m v is conserved to round-off.

use crate::geometry::{SimBox, V3};
use crate::kernel::{KernelKind, Prepared};
use crate::neighbour::{PairList, Shifts};
use crate::noise::{LANES, PairWords, Stream, oriented_pair_counter_words};
use crate::particles::Tag;
use crate::sweep::{PAIR_CHUNK, PairSink, PairTerm, sweep_pairs};
use rayon::iter::Either;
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

/// Pairs inside the support waiting for their force: up to [`LANES`] of them, with the
/// per-particle factors already combined, structure of arrays.
struct Batch {
    /// r_ij, by component.
    d: [[f64; LANES]; 3],
    /// |r_ij|².
    r2: [f64; LANES],
    /// h_ij (used without a uniform smoothing length).
    h: [f64; LANES],
    /// m_i m_j.
    mm: [f64; LANES],
    /// ρ_i ρ_j.
    rr: [f64; LANES],
    /// p_i/ρ_i² + p_j/ρ_j².
    pp: [f64; LANES],
    /// V_i V_j.
    vv: [f64; LANES],
    /// Wall factor β (1 without walls).
    beta: [f64; LANES],
    /// β v_ij, by component.
    v: [[f64; LANES]; 3],
    /// Noise orientation (±1, to the smaller tag) and Philox counter, as words (word 0, the block
    /// index, stays 0).
    orient: [f64; LANES],
    ctr: [[u32; LANES]; 4],
}

impl Default for Batch {
    fn default() -> Self {
        Self {
            d: [[0.0; LANES]; 3],
            r2: [1.0; LANES],
            h: [1.0; LANES],
            mm: [0.0; LANES],
            rr: [1.0; LANES],
            pp: [0.0; LANES],
            vv: [0.0; LANES],
            beta: [0.0; LANES],
            v: [[0.0; LANES]; 3],
            orient: [0.0; LANES],
            ctr: [[0; LANES]; 4],
        }
    }
}

/// The constants of one force pass.
struct Consts {
    a: f64,
    b: f64,
    sqrt_a: f64,
    sqrt_ab: f64,
    /// √(2 k_B T Δt)/Δt: the noise amplitude is √(β V_iV_jF_ij) times this.
    noise_scale: f64,
    noise: Option<Stream>,
    kernel: KernelKind,
    /// The kernel at the one smoothing length of all particles, if there is one.
    uniform: Option<Prepared>,
    /// Whether c_ij is wanted.
    want_coeff: bool,
}

/// The buffers of the force pass, kept between steps so that a step does not allocate.
#[derive(Debug, Clone, Default)]
pub struct ForceScratch {
    /// The packed per-particle inputs.
    part: Vec<Part>,
}

/// The per-particle inputs of the force pass, one record per particle.
#[derive(Debug, Clone, Copy, Default)]
struct Part {
    pos: [f64; 3],
    vel: [f64; 3],
    m: f64,
    rho: f64,
    /// p/ρ².
    p_rho2: f64,
    /// V = m/ρ.
    vol: f64,
}

/// Eq. (23) with the walls' Eq. (30) as a pair term of [`sweep_pairs`]; a pair's value is its
/// force on i and c_ij.
struct ForceTerm<'a> {
    pairs: &'a PairList,
    inp: &'a ForceInputs<'a>,
    part: &'a [Part],
    shifts: Shifts,
    consts: Consts,
}

impl PairTerm for ForceTerm<'_> {
    type Batch = Batch;
    type Value = (V3, f64);

    /// Cull at the support 2h_ij; gather r_ij, the combined per-particle factors, β v_ij and
    /// the noise key.
    #[inline(always)]
    fn gather(&self, p: usize, l: usize, batch: &mut Batch) -> bool {
        let (pairs, inp, consts) = (self.pairs, self.inp, &self.consts);
        let (i, j) = (pairs.i[p] as usize, pairs.j[p] as usize);
        let (a, b) = (&self.part[i], &self.part[j]);
        let d = self.shifts.displacement(a.pos, b.pos, pairs.image[p]);
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let (hij, support2) = match consts.uniform {
            Some(kp) => (kp.h, kp.support2),
            None => {
                let hij = 0.5 * (inp.h[i] + inp.h[j]);
                (hij, consts.kernel.support(hij).powi(2))
            }
        };
        if r2 >= support2 {
            // F = 0 at and beyond the support.
            return false;
        }
        batch.r2[l] = r2;
        if consts.uniform.is_none() {
            batch.h[l] = hij;
        }
        batch.mm[l] = a.m * b.m;
        batch.rr[l] = a.rho * b.rho;
        batch.pp[l] = a.p_rho2 + b.p_rho2;
        batch.vv[l] = a.vol * b.vol;
        let beta = inp.beta.map_or(1.0, |b| b[p]);
        batch.beta[l] = beta;
        for (x, &dx) in d.iter().enumerate() {
            batch.d[x][l] = dx;
            batch.v[x][l] = beta * (a.vel[x] - b.vel[x]);
        }
        if consts.noise.is_some() {
            let (orient, w) = oriented_pair_counter_words(inp.tag[i], inp.tag[j], pairs.image[p]);
            batch.orient[l] = orient;
            for (c, w) in batch.ctr[1..].iter_mut().zip(w) {
                c[l] = w;
            }
        }
        true
    }

    /// Eqs. (23)–(29), all lanes at once: the pressure and viscous force on i,
    /// m_i m_j (p_i/ρ_i² + p_j/ρ_j²) F r − V_iV_jF [a v + b e (e·v)], plus (with noise)
    /// N_ij/Δt = amp [√a ξ + (√(a+b) − √a)(e·ξ) e], amp = ±√(β V_iV_jF) √(2k_BTΔt)/Δt; and
    /// c_ij = m_i m_j F/(ρ_iρ_j) (if wanted). A pair with F = 0 or r = 0 gets no force and no
    /// noise.
    #[inline(always)]
    fn evaluate(
        &self,
        b: &Batch,
        _: &[usize; LANES],
        n: usize,
        words: &mut PairWords,
    ) -> [(V3, f64); LANES] {
        let k = &self.consts;
        let mut r = [0.0; LANES];
        let mut inv_r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = b.r2[l].sqrt();
            inv_r[l] = 1.0 / r[l];
        }
        let f = match k.uniform {
            Some(kp) => kp.f_recip_lanes(&r, &inv_r),
            None => k.kernel.f_lanes(&r, &b.h),
        };
        let mut coeff = [0.0; LANES];
        if k.want_coeff {
            for l in 0..LANES {
                coeff[l] = b.mm[l] * f[l] / b.rr[l];
            }
        }
        // The pairs' three normals (the noise-free pass draws none).
        let xi = match k.noise {
            Some(stream) => {
                words.fill_words(&stream, &b.ctr, 2);
                words.normals::<3>(n)
            }
            None => [[0.0; LANES]; 3],
        };
        let has_noise = k.noise.is_some();
        let mut out = [(V3::default(), 0.0); LANES];
        for l in 0..LANES {
            let e = [
                b.d[0][l] * inv_r[l],
                b.d[1][l] * inv_r[l],
                b.d[2][l] * inv_r[l],
            ];
            let v = [b.v[0][l], b.v[1][l], b.v[2][l]];
            let pres = b.mm[l] * b.pp[l] * f[l];
            let vvf = b.vv[l] * f[l];
            let ev = e[0] * v[0] + e[1] * v[1] + e[2] * v[2];
            // Momentum increment over dt, as a force; oriented to the smaller tag.
            let amp = b.orient[l] * (b.beta[l] * vvf).sqrt() * k.noise_scale;
            let ex = e[0] * xi[0][l] + e[1] * xi[1][l] + e[2] * xi[2][l];
            // Pairs with β = 0 (and the noise-free pass) draw nothing, and keep their bits: they add
            // −0, the exact identity of IEEE addition (+0 would turn a −0 into +0).
            let noisy = has_noise & (b.beta[l] > 0.0);
            // No force at all where F = 0 or r = 0.
            let acts = (f[l] != 0.0) & (r[l] != 0.0);
            let mut force = [0.0; 3];
            for x in 0..3 {
                let fx = pres * b.d[x][l] - vvf * (k.a * v[x] + k.b * e[x] * ev);
                let dn = amp * (k.sqrt_a * xi[x][l] + (k.sqrt_ab - k.sqrt_a) * ex * e[x]);
                let total = fx + if noisy { dn } else { -0.0 };
                force[x] = if acts { total } else { 0.0 };
            }
            out[l] = (V3(force), coeff[l]);
        }
        out
    }
}

/// The force pass's sink: each pair's force, and its c_ij where wanted; a culled pair gets zero in
/// both.
struct ForceSink<'a> {
    force: &'a mut [V3],
    coeff: Option<&'a mut [f64]>,
}

impl<'a> PairSink<(V3, f64)> for ForceSink<'a> {
    type Chunk = (&'a mut [V3], Option<&'a mut [f64]>);
    fn len(&self) -> usize {
        self.force.len()
    }
    fn chunks(self) -> impl IndexedParallelIterator<Item = Self::Chunk> {
        let force = self.force.par_chunks_mut(PAIR_CHUNK);
        match self.coeff {
            Some(coeff) => Either::Left(
                force
                    .zip(coeff.par_chunks_mut(PAIR_CHUNK))
                    .map(|(f, c)| (f, Some(c))),
            ),
            None => Either::Right(force.map(|f| (f, None))),
        }
    }
    #[inline(always)]
    fn put(chunk: &mut Self::Chunk, k: usize, (f, c): (V3, f64)) {
        chunk.0[k] = f;
        if let Some(cc) = &mut chunk.1 {
            cc[k] = c;
        }
    }
    #[inline(always)]
    fn cull(chunk: &mut Self::Chunk, k: usize) {
        Self::put(chunk, k, (V3::default(), 0.0));
    }
}

/// Pair forces on particle i of every pair (j gets the negative), Eq. (23) with the random
/// force N_ij/Δt from `stream` (`None`: no noise, the large-mass limit); for fluid–wall pairs
/// Eq. (30): v_ij → β v_ij (the wall particle moves with the wall) and noise × √β.
///
/// With `coeff`, also c_ij = m_i m_j F_ij/(ρ_i ρ_j) of every pair (the solute pair constant,
/// `diffusion::SolutePairs::coeff`), from the same F.
///
/// One [`sweep_pairs`] of the pair term; every pair's result depends on the pair alone (its noise
/// on its Philox counter), so neither the batching nor the thread count changes a bit.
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
    scratch: &mut ForceScratch,
) {
    // Per particle, packed so that a pair end is one gather: r, ṽ, m, ρ, p/ρ² and V = m/ρ.
    let part = &mut scratch.part;
    part.clear();
    part.resize(inp.p.len(), Part::default());
    part.par_iter_mut()
        .with_min_len(1024)
        .enumerate()
        .for_each(|(i, slot)| {
            let rho = inp.rho[i];
            *slot = Part {
                pos: inp.pos[i],
                vel: inp.vel[i],
                m: inp.mass[i],
                rho,
                p_rho2: inp.p[i] / (rho * rho),
                vol: inp.mass[i] / rho,
            };
        });
    let term = ForceTerm {
        pairs,
        inp,
        part,
        shifts: Shifts::new(sim_box),
        consts: Consts {
            a: params.a,
            b: params.b,
            sqrt_a: params.a.max(0.0).sqrt(),
            sqrt_ab: (params.a + params.b).max(0.0).sqrt(),
            noise_scale: noise.map_or(0.0, |(_, dt)| (2.0 * params.kt * dt).sqrt() / dt),
            noise: noise.map(|(s, _)| s),
            kernel,
            // One smoothing length everywhere (no multiscale): h_ij = h, normalisations once.
            uniform: inp
                .h
                .first()
                .filter(|&&h0| inp.h.iter().all(|&x| x == h0))
                .map(|&h0| kernel.prepared(h0)),
            want_coeff: coeff.is_some(),
        },
    };
    sweep_pairs(&term, ForceSink { force: out, coeff });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbour::build_pairs;
    use crate::noise::oriented_pair_counter;

    /// The force of one pair exactly as the per-pair loop before the batching computed it (the
    /// reference for [`pair_forces`]): Eq. (23) with the noise from the pair's own stream.
    #[allow(clippy::too_many_arguments)]
    fn reference(
        params: &MomentumParams,
        pairs: &PairList,
        sim_box: &SimBox,
        kernel: KernelKind,
        inp: &ForceInputs<'_>,
        noise: Option<(Stream, f64)>,
        p: usize,
    ) -> ([f64; 3], f64) {
        let (i, j) = (pairs.i[p] as usize, pairs.j[p] as usize);
        let d = Shifts::new(sim_box).displacement(inp.pos[i], inp.pos[j], pairs.image[p]);
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let uniform = inp.h.iter().all(|&x| x == inp.h[0]);
        let hij = 0.5 * (inp.h[i] + inp.h[j]);
        let support2 = if uniform {
            kernel.prepared(inp.h[0]).support2
        } else {
            kernel.support(hij).powi(2)
        };
        if r2 >= support2 {
            return ([0.0; 3], 0.0);
        }
        let r = r2.sqrt();
        let inv_r = 1.0 / r;
        let f = if uniform {
            kernel.prepared(inp.h[0]).f_recip(r, inv_r)
        } else {
            kernel.f(r, hij)
        };
        let coeff = inp.mass[i] * inp.mass[j] * f / (inp.rho[i] * inp.rho[j]);
        if f == 0.0 || r == 0.0 {
            return ([0.0; 3], coeff);
        }
        let pr = |k: usize| inp.p[k] / (inp.rho[k] * inp.rho[k]);
        let vo = |k: usize| inp.mass[k] / inp.rho[k];
        let e = [d[0] * inv_r, d[1] * inv_r, d[2] * inv_r];
        let beta = inp.beta.map_or(1.0, |b| b[p]);
        let v: [f64; 3] = std::array::from_fn(|x| beta * (inp.vel[i][x] - inp.vel[j][x]));
        let pres = inp.mass[i] * inp.mass[j] * (pr(i) + pr(j)) * f;
        let vvf = vo(i) * vo(j) * f;
        let ev = e[0] * v[0] + e[1] * v[1] + e[2] * v[2];
        let mut force: [f64; 3] =
            std::array::from_fn(|x| pres * d[x] - vvf * (params.a * v[x] + params.b * e[x] * ev));
        if let (Some((stream, dt)), true) = (noise, beta > 0.0) {
            let (orient, counter) = oriented_pair_counter(inp.tag[i], inp.tag[j], pairs.image[p]);
            let scale = (2.0 * params.kt * dt).sqrt() / dt;
            let amp = orient * (beta * vvf).sqrt() * scale;
            let mut rng = stream.pair(counter);
            let xi = [rng.normal(), rng.normal(), rng.normal()];
            let ex = e[0] * xi[0] + e[1] * xi[1] + e[2] * xi[2];
            let (sa, sab) = (
                params.a.max(0.0).sqrt(),
                (params.a + params.b).max(0.0).sqrt(),
            );
            for x in 0..3 {
                force[x] += amp * (sa * xi[x] + (sab - sa) * ex * e[x]);
            }
        }
        (force, coeff)
    }

    #[test]
    fn batched_pair_forces_equal_the_per_pair_formula_bit_for_bit() {
        // A jittered periodic lattice (some pairs beyond the support, one pair at r = 0 is not
        // possible here), every kernel, uniform and mixed h, with and without wall factors
        // (some β = 0) and noise.
        let n = 6;
        let a = 5.0;
        let l = n as f64 * a;
        let sim_box = SimBox::new([l; 3], [true; 3]);
        let mut pos = Vec::new();
        let mut vel = Vec::new();
        for k in 0..n * n * n {
            let c = [k % n, (k / n) % n, k / (n * n)];
            let jit = |s: usize| 0.9 * (((k * 7 + s * 13) % 11) as f64 / 11.0 - 0.5);
            pos.push(std::array::from_fn(|x| (c[x] as f64 + 0.5) * a + jit(x)));
            vel.push(std::array::from_fn(|x| 0.1 * jit(x + 3)));
        }
        let np = pos.len();
        let mass: Vec<f64> = (0..np).map(|k| 100.0 + (k % 3) as f64).collect();
        let rho: Vec<f64> = (0..np).map(|k| 0.8 + 0.01 * (k % 5) as f64).collect();
        let p: Vec<f64> = rho.iter().map(|r| 3.0 * (r - 0.75)).collect();
        let tag: Vec<Tag> = (0..np as u64).map(|k| (k * 37) % np as u64).collect();
        let params = MomentumParams::new(2.0, 0.3, 1.0);
        for kernel in KernelKind::ALL {
            for mixed in [false, true] {
                let h: Vec<f64> = (0..np)
                    .map(|k| {
                        if mixed {
                            6.0 + 0.3 * (k % 4) as f64
                        } else {
                            6.0
                        }
                    })
                    .collect();
                let cut: Vec<f64> = h.iter().map(|&h| kernel.support(h) + 0.5).collect();
                let pairs = build_pairs(&pos, &cut, &sim_box).unwrap();
                let beta: Vec<f64> = (0..pairs.len())
                    .map(|q| [1.0, 0.0, 1.5, 0.7][q % 4])
                    .collect();
                for walls in [false, true] {
                    let inp = ForceInputs {
                        pos: &pos,
                        vel: &vel,
                        mass: &mass,
                        rho: &rho,
                        p: &p,
                        h: &h,
                        tag: &tag,
                        beta: walls.then_some(beta.as_slice()),
                    };
                    for noise in [
                        None,
                        Some((Stream::new(5, crate::noise::Purpose::Velocity, 9), 0.01)),
                    ] {
                        let mut out = vec![V3::default(); pairs.len()];
                        let mut coeff = vec![0.0; pairs.len()];
                        pair_forces(
                            &params,
                            &pairs,
                            &sim_box,
                            kernel,
                            &inp,
                            noise,
                            &mut out,
                            Some(&mut coeff),
                            &mut ForceScratch::default(),
                        );
                        for q in 0..pairs.len() {
                            let (f, c) =
                                reference(&params, &pairs, &sim_box, kernel, &inp, noise, q);
                            assert_eq!(
                                out[q].0.map(f64::to_bits),
                                f.map(f64::to_bits),
                                "{kernel:?} mixed {mixed} walls {walls} pair {q}"
                            );
                            assert_eq!(coeff[q].to_bits(), c.to_bits());
                        }
                    }
                }
            }
        }
    }
}
