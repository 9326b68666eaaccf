//! Solute transport between particle pairs: SPH diffusion, GENERIC pair noise and drift
//! (MODEL §4.1–4.3; paper Eqs. (1)–(22)).
//!
//! Everything is written for the pair flux J_ij: the change of the solute mass m_i φ_i of particle
//! i caused by its partner j over one time step. J_ji = −J_ij, so Σ_i m_i φ_i is conserved to
//! round-off by construction (Eq. (9)).

use crate::entropy::chemical_potential;
use crate::geometry::SimBox;
use crate::kernel::KernelKind;
use crate::mobility::{mobility, mobility_lanes};
use crate::neighbour::PairList;
use crate::noise::{LANES, PairWords, Stream, oriented_pair_counter};
use crate::particles::Particles;
use crate::spec::{Scheme, SoluteParams};
use crate::sweep::{PAIR_CHUNK, PairTerm, sweep_pairs};
use crate::walls::{PairBoundary, WallEnd};
use rayon::prelude::*;

/// Per-pair constants of the solute pass, valid while positions and densities are unchanged.
#[derive(Debug, Clone, Default)]
pub struct SolutePairs {
    /// c_ij = m_i m_j F(r_ij, h_ij)/(ρ_i ρ_j), the common factor of drift and noise.
    pub coeff: Vec<f64>,
    /// +1 if tag_i < tag_j, else −1: the pair noise ξ_ij is +ξ on the smaller tag (Eq. (8));
    /// times −1 in an antithetic run ([`SoluteParams::noise_sign`]).
    pub orient: Vec<f64>,
    /// Philox counter of the pair (tags and image in the smaller tag's frame).
    pub counter: Vec<u128>,
    /// The neighbour-list build (`Counters::list_builds`) that `orient` and `counter` belong to;
    /// `None` when unknown (they are then rebuilt before use in a moving step).
    pub keys_of_build: Option<u64>,
}

impl SolutePairs {
    /// Evaluate the pair constants from positions, masses, smoothing lengths and densities;
    /// `noise_sign` as for [`Self::build_keys`].
    pub fn build(
        particles: &Particles,
        pairs: &PairList,
        sim_box: &SimBox,
        kernel: KernelKind,
        noise_sign: f64,
    ) -> Self {
        let n = pairs.len();
        let (pos, mass, h, rho) = (
            &particles.pos,
            &particles.mass,
            &particles.h,
            &particles.rho,
        );
        let mut out = Self {
            coeff: vec![0.0; n],
            keys_of_build: None,
            ..Self::default()
        };
        out.build_keys(particles, pairs, noise_sign);
        out.coeff
            .par_chunks_mut(PAIR_CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| {
                for (k, o) in chunk.iter_mut().enumerate() {
                    let p = c * PAIR_CHUNK + k;
                    let (a, b) = (pairs.i[p] as usize, pairs.j[p] as usize);
                    let d = pairs.displacement(p, pos, sim_box);
                    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    let f = kernel.f(r, 0.5 * (h[a] + h[b]));
                    *o = mass[a] * mass[b] * f / (rho[a] * rho[b]);
                }
            });
        out
    }

    /// Fill `orient` and `counter` (functions of the tags and images only, so valid until the
    /// pair list changes); `coeff` is left as it is. `noise_sign` (±1,
    /// [`SoluteParams::noise_sign`]) multiplies every orientation, so an antithetic run draws
    /// −ξ_ij where its partner draws +ξ_ij.
    pub fn build_keys(&mut self, particles: &Particles, pairs: &PairList, noise_sign: f64) {
        let n = pairs.len();
        let tag = &particles.tag;
        self.orient.resize(n, 0.0);
        self.counter.resize(n, 0);
        self.orient
            .par_chunks_mut(PAIR_CHUNK)
            .zip(self.counter.par_chunks_mut(PAIR_CHUNK))
            .enumerate()
            .for_each(|(c, (oc, cc))| {
                for (k, (o, ctr)) in oc.iter_mut().zip(cc.iter_mut()).enumerate() {
                    let p = c * PAIR_CHUNK + k;
                    let (a, b) = (pairs.i[p] as usize, pairs.j[p] as usize);
                    let (orient, counter) = oriented_pair_counter(tag[a], tag[b], pairs.image[p]);
                    (*o, *ctr) = (noise_sign * orient, counter);
                }
            });
    }
}

/// Wiener increments of the pair noise over a step: out_p = orient_p · √dt · ξ_p, ξ_p ~ N(0, 1)
/// drawn from `stream` at the pair's counter (MODEL §4.2, one normal per unordered pair).
pub fn draw_increments(stream: &Stream, sp: &SolutePairs, sqrt_dt: f64, out: &mut [f64]) {
    out.par_chunks_mut(PAIR_CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            let p0 = c * PAIR_CHUNK;
            let mut words = PairWords::default();
            for (l, lanes) in chunk.chunks_mut(LANES).enumerate() {
                let q = p0 + l * LANES;
                words.fill(stream, &sp.counter[q..q + lanes.len()], 1);
                for (k, o) in lanes.iter_mut().enumerate() {
                    *o = sp.orient[q + k] * sqrt_dt * words.rng(k).normal();
                }
            }
        });
}

/// μ_i for every particle (MODEL §4.2), with N_i = m_i/m_0. Only needed by the `generic` scheme.
pub fn chemical_potentials(params: &SoluteParams, phi: &[f64], mass: &[f64], out: &mut [f64]) {
    out.par_iter_mut().enumerate().for_each(|(i, mu)| {
        *mu = chemical_potential(params.entropy, mass[i] / params.molecule_mass, phi[i]);
    });
}

/// Where the pair Wiener increments of a solute update come from.
#[derive(Debug, Clone, Copy)]
pub enum Increments<'a> {
    /// Drawn on the fly: w_p = orient_p · √dt · ξ_p with ξ_p from the stream at the pair's counter
    /// (the fast path: nothing is stored).
    Draw {
        /// The step's stream.
        stream: Stream,
        /// √dt.
        sqrt_dt: f64,
    },
    /// Given per pair (Brownian-bridge sub-steps).
    Given(&'a [f64]),
}

/// Pair fluxes J_ij over a step of length `dt` with pair Wiener increments `w` (MODEL §4.3):
///
/// - `paper` (Eq. (21), g = 0): J = −2D c_ij (φ_i − φ_j) dt + G_ij w_ij;
/// - `generic`: J = [−2D Ψ_ij c_ij (μ_i − μ_j) + 2m_0 D c_ij (∂_iΨ/m_i − ∂_jΨ/m_j)] dt + G_ij w_ij,
///
/// with Eq. (18) G_ij² = 4 m_0 D Ψ_ij c_ij and the Itô drift of Eqs. (19)–(22).
///
/// Fluid–wall pairs (`boundary`, MODEL §6, Eq. (30)): the wall particle holds the Dirichlet value
/// φ_wall and is a reservoir. In both schemes the drift takes the linear form
/// J = −2D c_ij β (φ_f − φ_wall) dt (oriented into the pair's i), the noise is × √β with
/// Ψ(φ_f, φ_wall), and `generic` keeps the Itô drift of the fluid end, × β (the wall end's φ does
/// not move). Wall–wall pairs exchange nothing.
#[allow(clippy::too_many_arguments)]
pub fn pair_fluxes(
    params: &SoluteParams,
    pairs: &PairList,
    sp: &SolutePairs,
    boundary: Option<&PairBoundary>,
    phi: &[f64],
    mass: &[f64],
    mu: &[f64],
    w: Increments<'_>,
    dt: f64,
    out: &mut [f64],
) {
    let term = FluxTerm {
        params,
        pairs,
        sp,
        boundary,
        phi,
        mass,
        mu,
        w,
        dt,
    };
    sweep_pairs(&term, out);
}

/// Pairs with c_ij ≠ 0 waiting for their flux: up to [`LANES`], structure of arrays. Fluid–wall
/// pairs come with their drift and G computed (`wall`).
struct FluxBatch {
    cij: [f64; LANES],
    phi_i: [f64; LANES],
    phi_j: [f64; LANES],
    /// μ_i − μ_j (`generic`).
    dmu: [f64; LANES],
    /// m_i and m_j (`generic`).
    mass_i: [f64; LANES],
    mass_j: [f64; LANES],
    /// A fluid–wall pair, whose drift and G are `wall_drift` and `wall_g`.
    wall: [bool; LANES],
    wall_drift: [f64; LANES],
    wall_g: [f64; LANES],
}

impl Default for FluxBatch {
    fn default() -> Self {
        Self {
            cij: [0.0; LANES],
            phi_i: [0.5; LANES],
            phi_j: [0.5; LANES],
            dmu: [0.0; LANES],
            mass_i: [1.0; LANES],
            mass_j: [1.0; LANES],
            wall: [false; LANES],
            wall_drift: [0.0; LANES],
            wall_g: [0.0; LANES],
        }
    }
}

/// The solute flux of MODEL §4.3 (and §6 at walls) as a pair term of [`sweep_pairs`].
struct FluxTerm<'a> {
    params: &'a SoluteParams,
    pairs: &'a PairList,
    sp: &'a SolutePairs,
    boundary: Option<&'a PairBoundary>,
    phi: &'a [f64],
    mass: &'a [f64],
    mu: &'a [f64],
    w: Increments<'a>,
    dt: f64,
}

impl PairTerm for FluxTerm<'_> {
    type Batch = FluxBatch;
    type Value = f64;

    /// Cull pairs with c_ij = 0 (beyond the support, in a Verlet list with skin), wall–wall pairs
    /// and fluid–wall pairs with β = 0: they carry no flux and draw nothing. A fluid–wall pair
    /// gets its linear drift and G here (Eq. (30)).
    #[inline(always)]
    fn gather(&self, p: usize, l: usize, batch: &mut FluxBatch) -> bool {
        let FluxTerm {
            params,
            pairs,
            sp,
            boundary,
            phi,
            mass,
            mu,
            ..
        } = *self;
        let (d, m0) = (params.diffusivity, params.molecule_mass);
        let cij = sp.coeff[p];
        if cij == 0.0 {
            return false;
        }
        let (a, b) = (pairs.i[p] as usize, pairs.j[p] as usize);
        let end = boundary.map_or(WallEnd::None, |bd| bd.wall_end[p]);
        if end != WallEnd::None {
            let beta = boundary.map_or(0.0, |bd| bd.phi[p]);
            if end == WallEnd::Both || beta == 0.0 {
                return false;
            }
            let (psi, dpsi_i, dpsi_j) = mobility(params.mobility, phi[a], phi[b]);
            let ito = match (params.scheme, end) {
                (Scheme::Paper, _) => 0.0,
                (Scheme::Generic, WallEnd::J) => dpsi_i / mass[a],
                (Scheme::Generic, _) => -dpsi_j / mass[b],
            };
            batch.wall[l] = true;
            batch.wall_drift[l] =
                beta * (-2.0 * d * cij * (phi[a] - phi[b]) + 2.0 * m0 * d * cij * ito);
            batch.wall_g[l] = (4.0 * m0 * d * psi * cij * beta).sqrt();
        } else {
            batch.wall[l] = false;
        }
        batch.cij[l] = cij;
        batch.phi_i[l] = phi[a];
        batch.phi_j[l] = phi[b];
        if params.scheme == Scheme::Generic {
            batch.dmu[l] = mu[a] - mu[b];
            batch.mass_i[l] = mass[a];
            batch.mass_j[l] = mass[b];
        }
        true
    }

    /// Eqs. (18)–(22), all lanes at once: Ψ_ij, G_ij = √(4m_0DΨ_ij c_ij), the drift (paper, or
    /// GENERIC + Itô), J = drift·dt + G·w with w = ±√dt ξ from the pair's stream (or given);
    /// fluid–wall lanes take their gathered drift and G.
    #[inline(always)]
    fn evaluate(
        &self,
        b: &FluxBatch,
        pair: &[usize; LANES],
        n: usize,
        words: &mut PairWords,
    ) -> [f64; LANES] {
        let (params, sp, dt) = (self.params, self.sp, self.dt);
        let d = params.diffusivity;
        let m0 = params.molecule_mass;
        let [psi, dpsi_i, dpsi_j] = mobility_lanes(params.mobility, &b.phi_i, &b.phi_j);
        let mut drift = [0.0; LANES];
        let mut g = [0.0; LANES];
        for l in 0..LANES {
            let cij = b.cij[l];
            let dr = match params.scheme {
                Scheme::Paper => -2.0 * d * cij * (b.phi_i[l] - b.phi_j[l]),
                Scheme::Generic => {
                    let chem = -2.0 * d * psi[l] * cij * b.dmu[l];
                    let chem = if psi[l] > 0.0 { chem } else { 0.0 };
                    // (Dividing by the masses keeps the bits of ∂Ψ/m.)
                    chem + 2.0 * m0 * d * cij * (dpsi_i[l] / b.mass_i[l] - dpsi_j[l] / b.mass_j[l])
                }
            };
            let gl = (4.0 * m0 * d * psi[l] * cij).sqrt();
            drift[l] = if b.wall[l] { b.wall_drift[l] } else { dr };
            g[l] = if b.wall[l] { b.wall_g[l] } else { gl };
        }
        let mut j = [0.0; LANES];
        match self.w {
            Increments::Given(wv) => {
                for l in 0..n {
                    j[l] = drift[l] * dt + g[l] * wv[pair[l]];
                }
            }
            Increments::Draw { stream, sqrt_dt } => {
                let mut ctr = [[0u32; LANES]; 4];
                let mut orient = [0.0; LANES];
                for l in 0..n {
                    let k = sp.counter[pair[l]];
                    for (w, c) in ctr.iter_mut().enumerate() {
                        c[l] = (k >> (32 * w)) as u32;
                    }
                    orient[l] = sp.orient[pair[l]];
                }
                words.fill_words(&stream, &ctr, 1);
                let [xi] = words.normals::<1>(n);
                for l in 0..LANES {
                    j[l] = drift[l] * dt + g[l] * (orient[l] * sqrt_dt * xi[l]);
                }
            }
        }
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density::compute_densities;
    use crate::neighbour::build_pairs;
    use crate::particles::{Kind, NewParticle};
    use crate::spec::{BoundsPolicy, Entropy, Mobility};
    use crate::sweep::reduce_antisymmetric;

    /// J of one pair exactly as the per-pair loop before the batching computed it (the reference
    /// for [`pair_fluxes`]).
    #[allow(clippy::too_many_arguments)]
    fn reference(
        params: &SoluteParams,
        pairs: &PairList,
        sp: &SolutePairs,
        boundary: Option<&PairBoundary>,
        phi: &[f64],
        mass: &[f64],
        mu: &[f64],
        w: Increments<'_>,
        dt: f64,
        p: usize,
    ) -> f64 {
        let (d, m0) = (params.diffusivity, params.molecule_mass);
        let cij = sp.coeff[p];
        if cij == 0.0 {
            return 0.0;
        }
        let (a, b) = (pairs.i[p] as usize, pairs.j[p] as usize);
        let (psi, dpsi_i, dpsi_j) = mobility(params.mobility, phi[a], phi[b]);
        let end = boundary.map_or(WallEnd::None, |bd| bd.wall_end[p]);
        let (drift, g) = if end != WallEnd::None {
            let beta = boundary.map_or(0.0, |bd| bd.phi[p]);
            if end == WallEnd::Both || beta == 0.0 {
                return 0.0;
            }
            let ito = match (params.scheme, end) {
                (Scheme::Paper, _) => 0.0,
                (Scheme::Generic, WallEnd::J) => dpsi_i / mass[a],
                (Scheme::Generic, _) => -dpsi_j / mass[b],
            };
            let drift = beta * (-2.0 * d * cij * (phi[a] - phi[b]) + 2.0 * m0 * d * cij * ito);
            (drift, (4.0 * m0 * d * psi * cij * beta).sqrt())
        } else {
            let g = (4.0 * m0 * d * psi * cij).sqrt();
            let drift = match params.scheme {
                Scheme::Paper => -2.0 * d * cij * (phi[a] - phi[b]),
                Scheme::Generic => {
                    let chem = if psi > 0.0 {
                        -2.0 * d * psi * cij * (mu[a] - mu[b])
                    } else {
                        0.0
                    };
                    chem + 2.0 * m0 * d * cij * (dpsi_i / mass[a] - dpsi_j / mass[b])
                }
            };
            (drift, g)
        };
        match w {
            Increments::Given(wv) => drift * dt + g * wv[p],
            Increments::Draw { stream, sqrt_dt } => {
                let wp = sp.orient[p] * sqrt_dt * stream.pair(sp.counter[p]).normal();
                drift * dt + g * wp
            }
        }
    }

    /// `npairs` pairs among `np` particles, each particle in several (partners 1–3 tags on).
    fn overlapping_pairs(np: usize, npairs: usize) -> PairList {
        let (pi, pj): (Vec<u32>, Vec<u32>) = (0..npairs)
            .map(|q| ((q % 37) as u32, (q % 37 + 1 + q % 3) as u32))
            .unzip();
        PairList {
            incidence: crate::neighbour::Incidence::build(np, &pi, &pj),
            i: pi,
            j: pj,
            image: vec![[0; 3]; npairs],
        }
    }

    #[test]
    fn batched_pair_fluxes_equal_the_per_pair_formula_bit_for_bit() {
        // Both schemes and mobilities, φ including 0 and 1 (Ψ = 0 lanes), some pairs with c = 0,
        // fluid–wall pairs of both orientations and wall–wall pairs, drawn and given increments.
        let (np, npairs) = (40, 300);
        let pairs = overlapping_pairs(np, npairs);
        let phi: Vec<f64> = (0..np)
            .map(|k| [0.0, 1.0, 0.3, 0.5, 0.81, 0.07][k % 6])
            .collect();
        let mass: Vec<f64> = (0..np).map(|k| 90.0 + k as f64).collect();
        let mu: Vec<f64> = (0..np).map(|k| 0.1 * k as f64 - 1.0).collect();
        let tag: Vec<u64> = (0..np as u64).map(|k| (k * 11) % np as u64).collect();
        let mut sp = SolutePairs {
            coeff: (0..npairs)
                .map(|q| {
                    if q % 7 == 0 {
                        0.0
                    } else {
                        1e-3 * (1 + q % 5) as f64
                    }
                })
                .collect(),
            ..SolutePairs::default()
        };
        let mut ps = Particles::new();
        for k in 0..np {
            ps.push(NewParticle {
                kind: Kind::Fluid,
                pos: [0.0; 3],
                vel: [0.0; 3],
                mass: mass[k],
                phi: phi[k],
                h: 1.0,
                group: 0,
            });
        }
        ps.tag.copy_from_slice(&tag);
        sp.build_keys(&ps, &pairs, 1.0);
        let ends = [
            WallEnd::None,
            WallEnd::I,
            WallEnd::None,
            WallEnd::J,
            WallEnd::Both,
        ];
        let boundary = PairBoundary {
            wall_end: (0..npairs).map(|q| ends[q % 5]).collect(),
            velocity: vec![1.0; npairs],
            phi: (0..npairs).map(|q| [1.0, 1.3, 0.0, 2.0][q % 4]).collect(),
            wall_pairs: Vec::new(),
        };
        let given: Vec<f64> = (0..npairs).map(|q| 0.01 * (q as f64 - 150.0)).collect();
        let stream = Stream::new(3, crate::noise::Purpose::Solute, 4);
        for scheme in [Scheme::Paper, Scheme::Generic] {
            for mob in [Mobility::Harmonic, Mobility::Arithmetic] {
                let params = SoluteParams {
                    scheme,
                    entropy: Entropy::Stirling,
                    mobility: mob,
                    diffusivity: 0.7,
                    molecule_mass: 2.0,
                    bounds: BoundsPolicy::Stop,
                    antithetic: false,
                };
                for bd in [None, Some(&boundary)] {
                    for w in [
                        Increments::Given(&given),
                        Increments::Draw {
                            stream,
                            sqrt_dt: 0.1,
                        },
                    ] {
                        let mut out = vec![0.0; npairs];
                        pair_fluxes(
                            &params, &pairs, &sp, bd, &phi, &mass, &mu, w, 0.01, &mut out,
                        );
                        for (q, o) in out.iter().enumerate() {
                            let r =
                                reference(&params, &pairs, &sp, bd, &phi, &mass, &mu, w, 0.01, q);
                            assert_eq!(o.to_bits(), r.to_bits(), "{scheme:?} {mob:?} pair {q}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_flip_phi_to_one_minus_phi_reverses_every_pair_flux() {
        // The φ → 1 − φ symmetry behind issue #21's "fine − coarse offset is exactly 0 at
        // φ̄ = 0.5" (docs/validation.md): both entropies are symmetric, so μ (MODEL §4.2) is odd
        // about ½, Ψ even and ∂Ψ/∂φ_i odd; the drift of Eqs. (19)–(22) is then odd and G of
        // Eq. (18) even, so J_ij(1 − φ, −w) = −J_ij(φ, w) pair by pair. Since the pair noise
        // is symmetric in law (a ziggurat normal with a random sign), the law of {1 − φ_i} equals
        // the law of {φ_i} from a uniform φ̄ = ½ start, and every mean offset is 0. The check is
        // to round-off (10⁻¹² of the largest flux): a term that is not odd — an asymmetric
        // mobility or entropy, a drift sign — breaks it at O(1).
        let (np, npairs) = (40, 300);
        let pairs = overlapping_pairs(np, npairs);
        // φ spread about ½ (0.5 itself included), two masses a split factor 3 apart.
        let phi: Vec<f64> = (0..np)
            .map(|k| [0.5, 0.31, 0.62, 0.47, 0.55, 0.12, 0.93][k % 7])
            .collect();
        let flipped: Vec<f64> = phi.iter().map(|p| 1.0 - p).collect();
        let mass: Vec<f64> = (0..np)
            .map(|k| if k % 3 == 0 { 30.0 } else { 10.0 })
            .collect();
        let sp = SolutePairs {
            coeff: (0..npairs).map(|q| 1e-3 * (1 + q % 5) as f64).collect(),
            ..SolutePairs::default()
        };
        let w: Vec<f64> = (0..npairs).map(|q| 0.01 * (q as f64 - 150.0)).collect();
        let minus_w: Vec<f64> = w.iter().map(|x| -x).collect();
        for scheme in [Scheme::Paper, Scheme::Generic] {
            for entropy in [Entropy::Binomial, Entropy::Stirling] {
                for mobility in [Mobility::Harmonic, Mobility::Arithmetic] {
                    let params = SoluteParams {
                        scheme,
                        entropy,
                        mobility,
                        diffusivity: 0.7,
                        molecule_mass: 1.0,
                        bounds: BoundsPolicy::Stop,
                        antithetic: false,
                    };
                    let flux = |phi: &[f64], w: &[f64]| {
                        let mut mu = vec![0.0; np];
                        chemical_potentials(&params, phi, &mass, &mut mu);
                        let mut out = vec![0.0; npairs];
                        pair_fluxes(
                            &params,
                            &pairs,
                            &sp,
                            None,
                            phi,
                            &mass,
                            &mu,
                            Increments::Given(w),
                            0.01,
                            &mut out,
                        );
                        out
                    };
                    let (a, b) = (flux(&phi, &w), flux(&flipped, &minus_w));
                    let scale = a.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
                    assert!(scale > 0.0);
                    for (q, (x, y)) in a.iter().zip(&b).enumerate() {
                        assert!(
                            (x + y).abs() <= 1e-12 * scale,
                            "{scheme:?} {entropy:?} {mobility:?} pair {q}: J = {x}, flipped {y}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn sph_diffusion_of_a_linear_profile_is_zero_in_the_bulk_and_conserves_solute() {
        // Deterministic SPH diffusion (paper scheme, w = 0) of φ = linear in x on a non-periodic
        // axis: particles whose neighbours all have complete supports (4.8 < x < 7.2) see a zero
        // Laplacian by lattice symmetry.
        let mut ps = Particles::new();
        let a = 1.0;
        let n = 12;
        for iz in 0..6 {
            for iy in 0..6 {
                for ix in 0..n {
                    let x = (ix as f64 + 0.5) * a;
                    ps.push(NewParticle {
                        kind: Kind::Fluid,
                        pos: [x, (iy as f64 + 0.5) * a, (iz as f64 + 0.5) * a],
                        vel: [0.0; 3],
                        mass: 1.0,
                        phi: 0.3 + 0.01 * x,
                        h: 1.2 * a,
                        group: 0,
                    });
                }
            }
        }
        let sim_box = SimBox::new([n as f64 * a, 6.0, 6.0], [false, true, true]);
        let kernel = KernelKind::CubicSpline;
        let cut: Vec<f64> = ps.h.iter().map(|&h| kernel.support(h)).collect();
        let pairs = build_pairs(&ps.pos, &cut, &sim_box).unwrap();
        compute_densities(&mut ps, &pairs, &sim_box, kernel);
        let sp = SolutePairs::build(&ps, &pairs, &sim_box, kernel, 1.0);
        let params = SoluteParams {
            scheme: Scheme::Paper,
            entropy: Entropy::Stirling,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Stop,
            antithetic: false,
        };
        let mu = vec![0.0; ps.len()];
        let w = vec![0.0; pairs.len()];
        let w = Increments::Given(&w);
        let mut flux = vec![0.0; pairs.len()];
        pair_fluxes(
            &params, &pairs, &sp, None, &ps.phi, &ps.mass, &mu, w, 1.0, &mut flux,
        );
        let mut dm = vec![0.0; ps.len()];
        reduce_antisymmetric(&pairs.incidence, &flux, &mut dm);
        for (r, rate) in ps.pos.iter().zip(&dm) {
            let x = r[0];
            if x > 4.8 && x < 7.2 {
                assert!(rate.abs() < 1e-14, "interior rate {rate} at x={x}");
            }
        }
        let total: f64 = dm.iter().sum();
        assert!(total.abs() < 1e-15, "solute not conserved: {total}");
    }
}
