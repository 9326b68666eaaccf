//! Giant fluctuations: the linearised theory of the solute's non-equilibrium fluctuations in a
//! channel between two Dirichlet walls (MODEL §11, issue #21's stretch).
//!
//! A mean gradient g = dφ̄/dz between walls at z = 0 and z = L (φ fixed at both, no slip) couples
//! the solute to the velocity: a thermal velocity fluctuation v_z carries fluid of one φ̄ into a
//! layer of another. Linearised, for one wave vector k ∥ the walls (along x),
//!
//!   ∂_t δφ(z) = D_F (∂_z² − k²) δφ − g v_z(z) + (solute noise),
//!
//! with v_z the z-velocity of the (incompressible, isothermal) fluctuating Stokes flow. In the
//! bulk this gives the k⁻⁴ law S_neq(k) = k_BT g² / (ρ D_F (ν + D_F) k⁴) (Ortiz de Zárate &
//! Sengers; Donev et al. 2011); the walls cut it off for k ≲ π/L. What a simulation measures is the
//! mode of the whole channel, a_k = Σ_i m_i δφ_i e^{ik·r_i} ≈ ρ ∫ dV δφ e^{ik·r}, so the theory
//! here is that of the depth-integrated mode, with the walls' boundary conditions exact:
//!
//! - the solute in the Dirichlet eigenmodes s_p(z) = √(2/L) sin(pπz/L), rates
//!   b_p = D_F (k² + (pπ/L)²);
//! - the velocity in the no-slip Stokes eigenmodes w_q(z) of (∂_z² − k²)² w = −(a/ν)(∂_z² − k²) w,
//!   w = ∂_z w = 0 at both walls, orthonormal in the kinetic energy ∫ (|w|² + |∂_z w|²/k²) dz
//!   (the x-velocity follows from incompressibility, i k v_x + ∂_z v_z = 0), rates
//!   a_q = ν (k² + λ_q²); in equilibrium each carries k_BT/ρ per unit area (equipartition);
//! - the stationary covariance of the driven Ornstein–Uhlenbeck modes,
//!   ⟨y_p y_p'⟩_neq = g² (A k_BT/ρ) Σ_q M_pq M_p'q [1/(a_q + b_p) + 1/(a_q + b_p')] / (b_p + b_p'),
//!   M_pq = ∫ s_p w_q dz, and the depth integral Y = Σ_p I_p y_p, I_p = ∫ s_p dz.
//!
//! So ⟨|a_k|²⟩_neq = ρ A k_BT g² F(k) ([`Channel::response`]), with A the area of the walls; F
//! tends to the bulk L / (D_F (ν + D_F) k⁴) ([`Channel::bulk`]) for kL ≫ 1. Only the velocity
//! modes even about the channel's centre and the solute modes of odd p enter Y (the others
//! integrate to zero across the channel). The equilibrium part beside it is Σ_i m_i² var_i(φ)
//! (the local law at each particle's φ̄(z); a product measure, which the walls do not change).

use crate::verdict::{Check, ErrorSource, Verdict, judge, mean_and_error, pooled_tau, summary};
use crate::walls::{Resolution, channel_text, run_text};
use crate::{ValidateError, advance, case_config, start};
use mesomix_engine::diffusion::SolutePairs;
use mesomix_engine::entropy::chemical_potential;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::mobility::mobility;
use mesomix_engine::particles::{Kind, Particles};
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::{Scheme, SoluteParams};
use mesomix_engine::walls::{PairBoundary, Walls};
use mesomix_run::plot::{Figure, PALETTE, PlotError, draw_error_bars, draw_legend_at};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

/// The channel and the fluid's transport coefficients, in the simulation's units.
#[derive(Debug, Clone, Copy)]
pub struct Channel {
    /// Distance L between the walls' effective planes.
    pub length: f64,
    /// Kinematic viscosity ν = η/ρ.
    pub nu: f64,
    /// Solute diffusivity D_F = D/ρ (MODEL §9: ρ Dφ/Dt = ∇·(D∇φ)).
    pub diffusivity: f64,
    /// The SPH operators' symbols ([`Smoothing`]) for the rates of [`Channel::response`]; `None`
    /// for the continuum's D_F K² and ν K².
    pub smoothing: Option<Smoothing>,
}

/// The Fourier symbols of the SPH diffusion and SDPD viscous operators in a uniform medium,
/// relative to the continuum's: a mode e^{iK·r} of φ decays at D_F K² s_D(K), a transverse
/// velocity mode at ν K² s_ν(K), with (MODEL §3, §5; F = −W′/r, the sums over partners replaced
/// by integrals over a uniform density, as for moving particles without order)
///
///   s_D(K) = 2 ∫ d³r F(r) (1 − sin Kr/Kr) / K²,
///   s_ν(K) = ∫ d³r F(r) [a J₀(Kr) + b J₂(Kr)] / (η K²),  a = 5η/3 − ζ, b = 5(ζ + η/3),
///
/// J₀(x) = 1 − sin x/x and J₂(x) = ⟨(1 − cos(x μ)) (e·Â)²⟩ over directions e, Â ⊥ K (=
/// [2/3 − sin x/x + sin x/x + 2 cos x/x² − 2 sin x/x³]/2). Both → 1 as K → 0 (∫ d³r F r² = 3);
/// at Kh = 2 they are 0.748 and 0.774 for the cubic spline (ζ/η = 0.9/1.9): the smoothing slows
/// the modes the channel's flow term is made of, and F grows as 1/s².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothing {
    /// The kernel.
    pub kernel: KernelKind,
    /// Its smoothing length h (support 2h).
    pub h: f64,
    /// ζ/η.
    pub bulk_over_shear: f64,
}

/// Radial points of the symbols' quadrature (midpoint rule on [0, 2h]; the integrands are
/// smooth, the error ~10⁻⁷).
const SYMBOL_POINTS: usize = 2000;

impl Smoothing {
    /// ∫ d³r F(r) g(Kr) by the midpoint rule.
    fn radial(&self, k: f64, g: impl Fn(f64) -> f64) -> f64 {
        let support = self.kernel.support(self.h);
        let dr = support / SYMBOL_POINTS as f64;
        (0..SYMBOL_POINTS)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                4.0 * PI * r * r * self.kernel.f(r, self.h) * g(k * r) * dr
            })
            .sum()
    }

    /// s_D(K): the SPH diffusion operator's symbol over the continuum's D_F K².
    pub fn diffusion(&self, k: f64) -> f64 {
        if k * self.h < 1e-4 {
            return 1.0;
        }
        2.0 * self.radial(k, |x| 1.0 - x.sin() / x) / (k * k)
    }

    /// s_ν(K): the SDPD viscous operator's symbol on a transverse mode over ν K².
    pub fn viscous(&self, k: f64) -> f64 {
        if k * self.h < 1e-4 {
            return 1.0;
        }
        let (a, b) = (
            5.0 / 3.0 - self.bulk_over_shear,
            5.0 * (self.bulk_over_shear + 1.0 / 3.0),
        );
        let j2 = |x: f64| {
            let (s, c) = x.sin_cos();
            0.5 * (2.0 / 3.0 + 2.0 * c / (x * x) - 2.0 * s / (x * x * x))
        };
        self.radial(k, |x| a * (1.0 - x.sin() / x) + b * j2(x)) / (k * k)
    }
}

/// Intervals of the composite Simpson rule for the overlap integrals (the integrands are smooth;
/// the velocity modes' boundary layers are 1/k thick, resolved by ≥ 20 points up to kL = 200).
const SIMPSON_INTERVALS: usize = 4096;

impl Channel {
    /// The bulk limit of [`Channel::response`], L / (D_F (ν + D_F) k⁴): the k⁻⁴ law of giant
    /// fluctuations (MODEL §11) times the depth L.
    pub fn bulk(&self, k: f64) -> f64 {
        self.length / (self.diffusivity * (self.nu + self.diffusivity) * k.powi(4))
    }

    /// F(k) with ⟨|a_k|²⟩_neq = ρ A k_BT g² F(k): the non-equilibrium part of the depth-integrated
    /// solute mode at wave number k parallel to the walls, with `modes` solute and velocity modes
    /// of the contributing parity (the sum converges like modes⁻³; 3kL/π + 40 is ample).
    pub fn response(&self, k: f64, modes: usize) -> f64 {
        let l = self.length;
        let (d, nu) = (self.diffusivity, self.nu);
        let n = SIMPSON_INTERVALS;
        let dz = l / n as f64;
        let weight = |i: usize| -> f64 {
            let simpson = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            simpson * dz / 3.0
        };
        // Solute modes of odd p: I_p, rate b_p, values on the grid.
        let ps: Vec<usize> = (0..modes).map(|j| 2 * j + 1).collect();
        // The rates' symbols: the SPH operators' where given, else the continuum's 1.
        let sd = |x: f64| self.smoothing.map_or(1.0, |s| s.diffusion(x));
        let sn = |x: f64| self.smoothing.map_or(1.0, |s| s.viscous(x));
        let b: Vec<f64> = ps
            .iter()
            .map(|&p| {
                let k2 = k * k + (p as f64 * PI / l).powi(2);
                d * k2 * sd(k2.sqrt())
            })
            .collect();
        let integral: Vec<f64> = ps
            .iter()
            .map(|&p| (2.0 / l).sqrt() * 2.0 * l / (p as f64 * PI))
            .collect();
        // Velocity modes even about the centre: overlaps M_pq and rates a_q.
        let mut overlap = vec![vec![0.0; modes]; modes];
        let mut a = vec![0.0; modes];
        for (q, aq) in a.iter_mut().enumerate() {
            let mode = EvenStokesMode::new(k, l, q + 1);
            let k2 = k * k + mode.lambda * mode.lambda;
            *aq = nu * k2 * sn(k2.sqrt());
            let (mut norm, mut m) = (0.0_f64, vec![0.0; modes]);
            for i in 0..=n {
                let z = i as f64 * dz;
                let (w, dw) = mode.value(z - 0.5 * l);
                let wt = weight(i);
                norm += wt * (w * w + dw * dw / (k * k));
                for (mp, &p) in m.iter_mut().zip(&ps) {
                    *mp += wt * (2.0 / l).sqrt() * (p as f64 * PI * z / l).sin() * w;
                }
            }
            let norm = norm.sqrt();
            for (row, mp) in overlap.iter_mut().zip(m) {
                row[q] = mp / norm;
            }
        }
        let mut sum = 0.0;
        for i in 0..modes {
            for j in 0..modes {
                let mut s = 0.0;
                for q in 0..modes {
                    s +=
                        overlap[i][q] * overlap[j][q] * (1.0 / (a[q] + b[i]) + 1.0 / (a[q] + b[j]));
                }
                sum += integral[i] * integral[j] * s / (b[i] + b[j]);
            }
        }
        sum
    }

    /// D_F (k² + (π/L)²): the rate of the slowest solute mode at wave number k parallel to the
    /// walls (the p = 1 Dirichlet mode).
    pub fn slowest_rate(&self, k: f64) -> f64 {
        self.diffusivity * (k * k + (PI / self.length).powi(2))
    }

    /// H(k) = Σ_p I_p² / (k² + (pπ/L)²) = (L/k²) [1 − tanh(kL/2)/(kL/2)] (odd p; the sum in closed
    /// form): the depth-integrated long-range correlation of diffusion whose noise strength varies
    /// across the channel. The solute noise carries the mobility φ(1−φ) (MODEL §4.2, at the local
    /// mean), concave in z when φ̄ is linear, (φ̄(1−φ̄))'' = −2g²; the covariance equation then has
    /// the source D_F χ''(z) δ(r − r') beyond local equilibrium, χ = m_0 φ̄(1−φ̄)/ρ, and its
    /// solution in the Dirichlet modes gives ⟨|a_k|²⟩_lr = −ρ A m_0 g² H(k): fluctuations *below*
    /// local equilibrium, with or without flow (at k → 0, −(Δφ)²/12 of ∫χ, as for the exclusion
    /// process). H → L/k² for kL ≫ 1 and L³/12 for kL → 0.
    pub fn long_range(&self, k: f64) -> f64 {
        let x = 0.5 * k * self.length;
        let bracket = if x < 1e-3 {
            x * x / 3.0 - 2.0 * x.powi(4) / 15.0
        } else {
            1.0 - x.tanh() / x
        };
        self.length / (k * k) * bracket
    }

    /// The non-equilibrium part of ⟨|a_k|²⟩ relative to local equilibrium Σ_i m_i² var(φ_i) =
    /// ρ A m_0 ∫ φ̄(1−φ̄) dz, for walls at `phi` = (φ_lo, φ_hi) and a linear mean profile:
    /// g² (k_BT F(k) − m_0 H(k)) / (m_0 ∫ φ̄(1−φ̄) dz), the first term only where the particles move
    /// (`kt` = 0 for a fixed lattice). Depends on the wall planes' distance L and on kL, not on the
    /// particle mass or the area.
    pub fn relative_excess(&self, k: f64, phi: (f64, f64), kt: f64, m0: f64) -> f64 {
        let l = self.length;
        let g = (phi.1 - phi.0) / l;
        let (a, b) = phi;
        let variance_integral = l * (0.5 * (a + b) - (a * a + a * b + b * b) / 3.0);
        let flow = if kt > 0.0 {
            let modes = (3.0 * k * l / PI) as usize + 40;
            kt * self.response(k, modes)
        } else {
            0.0
        };
        g * g * (flow - m0 * self.long_range(k)) / (m0 * variance_integral)
    }
}

/// One solute pair of the fixed lattice: fluid particle of layer `i` and a partner.
#[derive(Debug, Clone, Copy)]
struct LatticePair {
    /// Layer of the fluid end.
    i: usize,
    /// Layer of the fluid partner, or the wall's φ.
    j: Partner,
    /// c_ij = m_i m_j F_ij/(ρ_i ρ_j) (MODEL §4.1).
    c: f64,
    /// The wall factor β of Eq. (30) (1 between fluid particles).
    beta: f64,
    /// r_i − r_j.
    dx: [f64; 3],
}

#[derive(Debug, Clone, Copy)]
enum Partner {
    Layer(usize),
    Wall(f64),
}

/// The exact linear theory of the solute's fluctuations on a fixed lattice between Dirichlet
/// walls (MODEL §4, §6): the discrete counterpart of [`Channel::relative_excess`] at k_BT = 0,
/// built from a simulation's own pairs (c_ij, β_ij), so the lattice, the walls and the scheme are
/// those of the run. The lattice is translation invariant in x and y, so each wave vector k ∥ the
/// walls couples only the layers' amplitudes x_l = Σ_{i∈l} m δφ_i e^{ik·r_i}:
///
/// - the steady mean φ̄_l per layer: the zero of the scheme's deterministic pair drift (Eq. (21)
///   or its GENERIC form with the Itô term; the walls' linear drift × β), by Newton's method;
/// - linearised about it, dx = A x dt + dW, with A from the drift's derivatives at φ̄ and the noise
///   covariance Q dt from G_ij² = 4 m_0 D Ψ(φ̄_i, φ̄_j) c_ij β_ij (Eq. (18)) pair by pair;
/// - the Euler–Maruyama step's stationary covariance C = (I + AΔt) C (I + AΔt)ᵀ + Q Δt (so the
///   scheme's time-step bias is in it), and ⟨|a_k|²⟩ = Σ_ll' C_ll'.
///
/// The mean profile includes the O(1/N) shift that the fluctuations give a nonlinear drift
/// (`residual`); the fluctuations' linear drift is the `paper` form for both
/// schemes (see [`LatticeChannel::mode_power`]), so that at a uniform φ̄ the model gives the
/// exact local equilibrium and the excess is what the gradient adds.
#[derive(Debug, Clone)]
pub struct LatticeChannel {
    /// z of the fluid layers, increasing.
    pub z: Vec<f64>,
    /// The steady mean φ̄ of each layer.
    pub phi: Vec<f64>,
    /// Fluid particles per layer.
    pub per_layer: usize,
    mass: f64,
    params: SoluteParams,
    pairs: Vec<LatticePair>,
}

impl LatticeChannel {
    /// The theory of the fixed lattice of `sim` (fluid particles of one mass on complete layers
    /// normal to z, wall particles holding their φ).
    pub fn from_sim(sim: &Simulation) -> Result<Self, String> {
        let spec = sim.spec();
        let params = spec
            .solute
            .ok_or("the giant-fluctuation theory needs the solute on")?;
        let ps = sim.particles();
        let fluid: Vec<usize> = (0..ps.len())
            .filter(|&i| ps.kind[i] == Kind::Fluid)
            .collect();
        let Some(&first) = fluid.first() else {
            return Err("the channel has no fluid particles".into());
        };
        let mass = ps.mass[first];
        if fluid.iter().any(|&i| ps.mass[i] != mass) {
            return Err("the fluid particles must all have one mass".into());
        }
        let mut z: Vec<f64> = fluid.iter().map(|&i| ps.pos[i][2]).collect();
        z.sort_by(f64::total_cmp);
        z.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
        let layer = |zi: f64| z.iter().position(|&zl| (zl - zi).abs() < 1e-6);
        let per_layer = fluid.len() / z.len();
        if per_layer * z.len() != fluid.len() {
            return Err("the fluid layers are not complete".into());
        }
        let pairs = sim.pairs();
        let sp = SolutePairs::build(ps, pairs, &spec.sim_box, spec.kernel, 1.0);
        let walls = Walls::from_lattices(&spec.lattices, spec.walls);
        let boundary = PairBoundary::build(ps, pairs, &walls);
        let mut out = Vec::new();
        for p in 0..pairs.len() {
            let c = sp.coeff[p];
            let (a, b) = (pairs.i[p] as usize, pairs.j[p] as usize);
            let (f, other, beta) = match (ps.kind[a], ps.kind[b]) {
                (Kind::Fluid, Kind::Fluid) => (a, b, 1.0),
                (Kind::Fluid, Kind::Wall) => (a, b, boundary.phi[p]),
                (Kind::Wall, Kind::Fluid) => (b, a, boundary.phi[p]),
                (Kind::Wall, Kind::Wall) => continue,
            };
            if c == 0.0 || beta == 0.0 {
                continue;
            }
            let i = layer(ps.pos[f][2]).ok_or("a fluid particle off the layers")?;
            let j = if ps.kind[other] == Kind::Fluid {
                Partner::Layer(layer(ps.pos[other][2]).ok_or("a fluid particle off the layers")?)
            } else {
                Partner::Wall(ps.phi[other])
            };
            let dx = std::array::from_fn(|d| ps.pos[f][d] - ps.pos[other][d]);
            out.push(LatticePair { i, j, c, beta, dx });
        }
        let mut lattice = Self {
            phi: vec![0.0; z.len()],
            z,
            per_layer,
            mass,
            params,
            pairs: out,
        };
        lattice.phi = lattice.steady_profile()?;
        Ok(lattice)
    }

    /// The deterministic solute flux into the fluid end of `p` at layer values `phi` (MODEL §4.3
    /// and §6: the scheme's pair drift; at a wall the linear drift × β, with the fluid end's Itô
    /// term in the GENERIC scheme).
    fn drift(&self, p: &LatticePair, phi_i: f64, phi_j: f64) -> f64 {
        self.drift_terms(p, phi_i, phi_j, true)
    }

    /// [`Self::drift`], with the GENERIC scheme's Itô terms (`ito`) or without them.
    fn drift_terms(&self, p: &LatticePair, phi_i: f64, phi_j: f64, ito: bool) -> f64 {
        let SoluteParams {
            scheme,
            entropy,
            mobility: kind,
            diffusivity: d,
            molecule_mass: m0,
            ..
        } = self.params;
        let m = self.mass;
        let (psi, dpsi_i, dpsi_j) = mobility(kind, phi_i, phi_j);
        let ito = if ito && scheme == Scheme::Generic {
            1.0
        } else {
            0.0
        };
        match (p.j, scheme) {
            (Partner::Wall(_), _) => {
                p.beta * (-2.0 * d * p.c * (phi_i - phi_j) + ito * 2.0 * m0 * d * p.c * dpsi_i / m)
            }
            (Partner::Layer(_), Scheme::Paper) => -2.0 * d * p.c * (phi_i - phi_j),
            (Partner::Layer(_), Scheme::Generic) => {
                let n = m / m0;
                let dmu =
                    chemical_potential(entropy, n, phi_i) - chemical_potential(entropy, n, phi_j);
                -2.0 * d * psi * p.c * dmu + ito * 2.0 * m0 * d * p.c * (dpsi_i - dpsi_j) / m
            }
        }
    }

    fn partner_phi(p: &LatticePair, phi: &[f64]) -> f64 {
        match p.j {
            Partner::Layer(j) => phi[j],
            Partner::Wall(w) => w,
        }
    }

    /// The mean drift into a particle of each layer at layer values `phi`, to second order in
    /// the fluctuations: each pair's drift f(φ_i, φ_j) plus ½ var_i ∂²f/∂φ_i² + ½ var_j ∂²f/∂φ_j²
    /// with the one-particle variances of Eq. (31) (the drift of the GENERIC scheme is not linear
    /// in φ, so fluctuations of O(1/N) shift the mean profile by O(1/N); the `paper` drift is
    /// linear and has no such term).
    fn residual(&self, phi: &[f64]) -> Vec<f64> {
        let m0 = self.params.molecule_mass;
        let var = |x: f64| m0 * x * (1.0 - x) / self.mass;
        let e = 1e-4;
        let mut r = vec![0.0; phi.len()];
        for p in &self.pairs {
            let (pi, pj) = (phi[p.i], Self::partner_phi(p, phi));
            let f = self.drift(p, pi, pj);
            let fii = (self.drift(p, pi + e, pj) - 2.0 * f + self.drift(p, pi - e, pj)) / (e * e);
            let f = f + 0.5 * var(pi) * fii;
            let f = if let Partner::Layer(_) = p.j {
                let fjj = (self.drift(p, pi, pj + e) - 2.0 * self.drift(p, pi, pj)
                    + self.drift(p, pi, pj - e))
                    / (e * e);
                f + 0.5 * var(pj) * fjj
            } else {
                f
            };
            r[p.i] += f;
            if let Partner::Layer(j) = p.j {
                r[j] -= f;
            }
        }
        r
    }

    /// φ̄ per layer where the deterministic drift vanishes (Newton's method from the straight line
    /// between the walls' values).
    fn steady_profile(&self) -> Result<Vec<f64>, String> {
        // The walls' values: those paired with the lowest and the highest layer.
        let (mut lo, mut hi) = ((usize::MAX, 0.0), (0, 0.0));
        for p in &self.pairs {
            if let Partner::Wall(w) = p.j {
                if p.i < lo.0 {
                    lo = (p.i, w);
                }
                if p.i >= hi.0 {
                    hi = (p.i, w);
                }
            }
        }
        let walls = [lo.1, hi.1];
        let n = self.z.len();
        let mut phi: Vec<f64> = (0..n)
            .map(|l| walls[0] + (walls[1] - walls[0]) * (l as f64 + 0.5) / n as f64)
            .collect();
        for _ in 0..50 {
            let r = self.residual(&phi);
            let eps = 1e-7;
            let mut jac = vec![vec![0.0; n]; n];
            for c in 0..n {
                let mut up = phi.clone();
                up[c] += eps;
                let mut down = phi.clone();
                down[c] -= eps;
                let (ru, rd) = (self.residual(&up), self.residual(&down));
                for (row, (u, d)) in jac.iter_mut().zip(ru.iter().zip(&rd)) {
                    row[c] = (u - d) / (2.0 * eps);
                }
            }
            let step = solve(jac, r.iter().map(|v| -v).collect())?;
            let largest = step.iter().map(|v| v.abs()).fold(0.0, f64::max);
            for (p, s) in phi.iter_mut().zip(step) {
                *p += s;
            }
            // Newton converges quadratically; the numerical second derivatives leave a floor
            // of ~1e-10 in φ.
            if largest < 1e-9 {
                return Ok(phi);
            }
        }
        Err("the steady profile did not converge".into())
    }

    /// (∂f/∂φ_i, ∂f/∂φ_j) of pair `p`'s drift at (`pi`, `pj`) without its Itô terms, scaled as
    /// [`Self::mode_power`] explains (∂f/∂φ_j unused for a wall partner).
    fn response(&self, p: &LatticePair, pi: f64, pj: f64) -> (f64, f64) {
        let eps = 1e-7;
        let f = |a: f64, b: f64| self.drift_terms(p, a, b, false);
        let dfi = (f(pi + eps, pj) - f(pi - eps, pj)) / (2.0 * eps);
        let dfj = (f(pi, pj + eps) - f(pi, pj - eps)) / (2.0 * eps);
        let f = match (p.j, self.params.scheme) {
            (Partner::Layer(_), Scheme::Generic) => {
                let x = 0.5 * (pi + pj);
                let n = self.mass / self.params.molecule_mass;
                let mu = |y: f64| chemical_potential(self.params.entropy, n, y);
                x * (1.0 - x) * (mu(x + 1e-6) - mu(x - 1e-6)) / 2e-6
            }
            _ => 1.0,
        };
        (dfi / f, dfj / f)
    }

    /// ⟨|a_k|²⟩ of the linear model at wave vector `k` ∥ the walls and time step `dt` (0: the
    /// continuous-time limit).
    pub fn mode_power(&self, k: [f64; 3], dt: f64) -> Result<f64, String> {
        let n = self.z.len();
        let mn = self.mass * self.per_layer as f64;
        let SoluteParams {
            mobility: kind,
            diffusivity: d,
            molecule_mass: m0,
            ..
        } = self.params;
        let mut a = vec![vec![0.0; n]; n];
        let mut q = vec![vec![0.0; n]; n];
        for p in &self.pairs {
            let (pi, pj) = (self.phi[p.i], Self::partner_phi(p, &self.phi));
            // The drift's derivatives at the mean (the GENERIC drift between layers of
            // different φ̄ is not the `paper` one: its Ψ(μ_i − μ_j) responds to δφ_i by
            // Ψμ′ + ∂Ψ(μ_i − μ_j), 0.8 of 2D c between the layers at 0.18 and 0.34), without
            // the Itô terms and each fluid–fluid pair's divided by f = φ̄(1−φ̄)μ′(φ̄) at its mean
            // φ̄: both are O(1/N) corrections that make the *nonlinear* dynamics sample the
            // exact law, whose variance is Eq. (31) (within 0.0 % at m = 100, MODEL §4.4); kept in
            // a Gaussian theory with the noise at the mean they would balance to m_0/(m μ′)
            // instead, 1.6–2.4 % above it at φ̄ = 0.25–0.18. Without them the model is in exact
            // local equilibrium at a uniform φ̄ (tested), and what is left is the gradient's.
            let (dfi, dfj) = self.response(p, pi, pj);
            let g2 = 4.0 * m0 * d * mobility(kind, pi, pj).0 * p.c * p.beta;
            a[p.i][p.i] += dfi / mn;
            q[p.i][p.i] += g2;
            if let Partner::Layer(j) = p.j {
                // The lattice is symmetric under x → −x, y → −y: the phases' sine parts cancel in
                // the sums over pairs, and A and Q are real.
                let cos = (k[0] * p.dx[0] + k[1] * p.dx[1] + k[2] * p.dx[2]).cos();
                a[p.i][j] += dfj * cos / mn;
                a[j][p.i] -= dfi * cos / mn;
                a[j][j] -= dfj / mn;
                q[j][j] += g2;
                q[p.i][j] -= g2 * cos;
                q[j][p.i] -= g2 * cos;
            }
        }
        // A C + C Aᵀ + Δt A C Aᵀ + Q = 0 as one linear system for the n² entries of C.
        let size = n * n;
        let mut m = vec![vec![0.0; size]; size];
        for r in 0..n {
            for c in 0..n {
                let row = r * n + c;
                for s in 0..n {
                    m[row][s * n + c] += a[r][s];
                    m[row][r * n + s] += a[c][s];
                    for t in 0..n {
                        m[row][s * n + t] += dt * a[r][s] * a[c][t];
                    }
                }
            }
        }
        let rhs: Vec<f64> = (0..size).map(|e| -q[e / n][e % n]).collect();
        let cov = solve(m, rhs)?;
        Ok(cov.iter().sum())
    }

    /// Local equilibrium Σ_i m_i² var_i = Σ_l N m m_0 φ̄_l(1−φ̄_l) (Eq. (31) at each layer's mean).
    pub fn local_equilibrium(&self) -> f64 {
        let mn = self.mass * self.per_layer as f64;
        let m0 = self.params.molecule_mass;
        self.phi.iter().map(|&p| mn * m0 * p * (1.0 - p)).sum()
    }

    /// What the gradient adds to ⟨|a_k|²⟩, relative to local equilibrium
    /// ([`LatticeChannel::local_equilibrium`]).
    pub fn relative_excess(&self, k: [f64; 3], dt: f64) -> Result<f64, String> {
        Ok(self.mode_power(k, dt)? / self.local_equilibrium() - 1.0)
    }
}

/// Solve M x = b by Gaussian elimination with partial pivoting (the systems here are small:
/// the layers, or their squares).
fn solve(mut m: Vec<Vec<f64>>, mut b: Vec<f64>) -> Result<Vec<f64>, String> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))
            .unwrap_or(col);
        if m[piv][col] == 0.0 {
            return Err("singular linear system".into());
        }
        m.swap(col, piv);
        b.swap(col, piv);
        let (upper, lower) = m.split_at_mut(col + 1);
        let pivot_row = &upper[col];
        for (k, row) in lower.iter_mut().enumerate() {
            let f = row[col] / pivot_row[col];
            if f != 0.0 {
                for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
                b[col + 1 + k] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| m[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / m[r][r];
    }
    Ok(x)
}

// ---------------------------------------------------------------------------------------------
// `mesomix validate giant-fluctuations`
// ---------------------------------------------------------------------------------------------

/// Default transverse box size W (the modes' wave numbers are 2πn/W); the walls' planes are
/// W/2 apart ([`GiantOptions::length`]): kL = π at the first mode, where the walls' cut-off
/// bends the response.
const WIDTH: f64 = 50.0;
/// The walls' φ by default: a steep gradient, since every non-equilibrium term grows as (Δφ)².
const WALLS: (f64, f64) = (0.1, 0.9);
/// Time step of the fixed lattice (λΔt ≈ 0.02 for the fastest particle relaxation λ ≈ 0.25:
/// the Euler–Maruyama bias is small and, in any case, in the theory).
const DT: f64 = 0.1;
/// Relaxation from the straight profile before sampling: 8 relaxation times of the slowest
/// layer mode, 1/(D_F (π/L)²) ≈ 51... of the k = 0 profile, and ≥ 8 of every mode sampled.
const T_RELAX: f64 = 400.0;
/// Samples every this many steps (0.5 time units; the fastest mode sampled relaxes in ~3).
const SAMPLE_EVERY: u64 = 5;
/// The mode classes, k = (2π/W)(a, b, 0) for these (a, b) and their images under the square
/// lattice's rotations and reflections (which the lattice theory gives the same value); a
/// vector and its negative are one mode (a_{−k} = a_k*), so (a, 0) and (a, a) have two modes, the
/// others four.
const CLASSES: [(i32, i32); 6] = [(1, 0), (1, 1), (2, 0), (2, 1), (3, 0), (4, 0)];

/// The independent wave vectors of class (a, b), in units of 2π/W.
fn members((a, b): (i32, i32)) -> Vec<[i32; 2]> {
    let mut out: Vec<[i32; 2]> = Vec::new();
    for v in [[a, b], [b, a], [a, -b], [b, -a]] {
        if !out.iter().any(|w| *w == v || *w == [-v[0], -v[1]]) {
            out.push(v);
        }
    }
    out
}
/// Allowance of each excess check (fraction of local equilibrium): what the linear theory leaves
/// open at O(1/N), N = m/m_0 = 100 molecules — the one-particle laws that the nonlinear scheme
/// samples (the binomial law between fluid particles, the walls' reservoir law next to them)
/// agree with Eq. (31) only to that order, and linearising with or without the terms of that
/// order (the Itô drift, the factor φ(1−φ)μ′) moves the predicted excess by up to 1.7 % of local
/// equilibrium (docs/validation.md).
const ALLOWANCE: f64 = 0.01;

/// `generic`/`binomial`: the default model, whose equilibrium law is exact.
const SOLUTE: &str = "[concentration]\nscheme = \"generic\"\nentropy = \"binomial\"\n";

/// Options of `validate giant-fluctuations`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GiantOptions {
    /// Short version (a quarter of the production time).
    pub quick: bool,
    /// Independent sample: the run's seed is 7001 + 10⁶ × `seed`.
    pub seed: u64,
    /// Moving particles (SDPD between no-slip walls: the flow's k⁻⁴ term joins the long-range
    /// one) instead of the fixed lattice.
    pub moving: bool,
    /// Threads of the moving case (the fixed lattice runs on one).
    pub threads: usize,
    /// φ of the lower and the upper wall (default 0.1 and 0.9; equal values are the control
    /// without gradient, where every mode is at local equilibrium).
    pub walls: (f64, f64),
    /// Transverse box size W (a multiple of the lattice spacing 5); the walls' distance is W/2,
    /// so that the first mode sits at kL = π for every W.
    pub width: f64,
}

impl Default for GiantOptions {
    fn default() -> Self {
        Self {
            quick: false,
            seed: 0,
            moving: false,
            threads: 1,
            walls: WALLS,
            width: WIDTH,
        }
    }
}

impl GiantOptions {
    /// The distance between the wall planes, W/2.
    fn length(&self) -> f64 {
        0.5 * self.width
    }

    /// The straight profile between the walls' φ at the wall planes, at height z.
    fn line(&self, z: f64) -> f64 {
        let xi = ((z - Resolution::FINE.wall()) / self.length()).clamp(0.0, 1.0);
        self.walls.0 + (self.walls.1 - self.walls.0) * xi
    }

    /// The scale of the profile checks: Δφ, or a tenth of φ's range where the walls agree.
    fn profile_scale(&self) -> f64 {
        (self.walls.1 - self.walls.0).abs().max(0.1)
    }

    /// Production time: the fixed lattice 64 000 (quick 16 000); moving particles 640 (quick
    /// 160) relaxation times of the slowest layer mode of the first k, 1/(D_F (k₁² + (π/L)²)) —
    /// at W = 50 16 200 (4050), at W = 100 64 800 (16 200).
    fn production(&self) -> f64 {
        if self.moving {
            let tau = 1.0 / self.channel().slowest_rate(2.0 * PI / self.width);
            let relaxations = if self.quick { 160.0 } else { 640.0 };
            (relaxations * tau / 50.0).ceil() * 50.0
        } else if self.quick {
            16000.0
        } else {
            64000.0
        }
    }

    /// Relaxation before sampling: 8 relaxation times of the slowest mode sampled, and at least
    /// [`T_RELAX`] (the moving lattice start melts, and its heat leaves in ~100 time units).
    fn relaxation(&self) -> f64 {
        if self.moving {
            (8.0 / self.channel().slowest_rate(2.0 * PI / self.width)).max(T_RELAX)
        } else {
            T_RELAX
        }
    }

    /// The channel's continuum: L and the fluid of Sec. VI (η = 1.9, D = 1, ρ = 0.8).
    fn channel(&self) -> Channel {
        Channel {
            length: self.length(),
            nu: 1.9 / 0.8,
            diffusivity: 1.0 / 0.8,
            smoothing: None,
        }
    }

    /// The channel with the SPH operators' symbols of the fine particles (the default kernel,
    /// h = 6, ζ/η = 0.9/1.9): the moving case's reference.
    fn smoothed_channel(&self) -> Channel {
        Channel {
            smoothing: Some(Smoothing {
                kernel: KernelKind::default(),
                h: Resolution::FINE.h,
                bulk_over_shear: 0.9 / 1.9,
            }),
            ..self.channel()
        }
    }
}

/// One mode class of the table.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct GiantRow {
    /// The class (a, b) of k = (2π/W)(a, b, 0).
    pub class: [i32; 2],
    /// Independent wave vectors averaged.
    pub modes: usize,
    /// |k|.
    pub k: f64,
    /// kL.
    pub kl: f64,
    /// Measured ⟨|a_k|²⟩ (mean over the class's wave vectors).
    pub power: f64,
    /// Local equilibrium Σ_i m_i² var_i at the measured layer means (Eq. (31)).
    pub local_equilibrium: f64,
    /// Measured ⟨|a_k|²⟩ / local equilibrium − 1.
    pub excess: f64,
    /// Its standard error (τ_int of the class's series).
    pub excess_stderr: f64,
    /// The excess the check holds it to: the lattice theory at the run's Δt (fixed lattice),
    /// the flow term with the SPH symbols and the continuum's long-range term together (moving
    /// particles).
    pub reference: f64,
    /// The lattice theory at the run's Δt (fixed lattice only).
    pub lattice: Option<f64>,
    /// The lattice theory at Δt → 0 (fixed lattice only).
    pub lattice_continuous_time: Option<f64>,
    /// The continuum's long-range term, −g² m_0 H(k)/(m_0 ∫φ̄(1−φ̄)) ([`Channel::long_range`]).
    pub continuum: f64,
    /// The flow term of the reference, g² k_BT F(k)/(m_0 ∫φ̄(1−φ̄)) ([`Channel::response`] with
    /// the SPH operators' symbols, [`Smoothing`]; 0 on the fixed lattice).
    pub flow: f64,
    /// The same with the continuum's rates D_F K² and ν K² (0 on the fixed lattice).
    pub flow_continuum: f64,
    /// Relaxation times of the class's slowest layer mode in the production run.
    pub relaxations: f64,
}

impl GiantRow {
    /// Class `c`'s row from its power series (mean over the class's wave vectors `vectors`):
    /// the measurement, with the theory's fields 0 (or `None`) for the caller to fill.
    fn measured(
        c: usize,
        vectors: &[[f64; 3]],
        power: &[f64],
        local_equilibrium: f64,
        o: &GiantOptions,
        time: f64,
    ) -> Self {
        let k = vectors[0][0].hypot(vectors[0][1]);
        let (mean, err) = mean_and_error(power, pooled_tau(&[power]));
        let (a, b) = CLASSES[c];
        Self {
            class: [a, b],
            modes: vectors.len(),
            k,
            kl: k * o.length(),
            power: mean,
            local_equilibrium,
            excess: mean / local_equilibrium - 1.0,
            excess_stderr: err / local_equilibrium,
            reference: 0.0,
            lattice: None,
            lattice_continuous_time: None,
            continuum: 0.0,
            flow: 0.0,
            flow_continuum: 0.0,
            relaxations: time * o.channel().slowest_rate(k),
        }
    }
}

/// One fluid layer's mean φ.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct LayerRow {
    /// Height.
    pub z: f64,
    /// The steady mean: the lattice theory's (fixed lattice), the line between the walls' planes
    /// at the bin's centre (moving particles).
    pub theory: f64,
    /// Measured mean (moving particles: the line at the bin's centre plus the mean of
    /// φ_i − φ̄(z_i) over the bin's particles, each at its own height).
    pub measured: f64,
    /// Its standard error.
    pub stderr: f64,
}

/// The validation's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct GiantReport {
    /// The mode classes.
    pub rows: Vec<GiantRow>,
    /// The mean profile.
    pub layers: Vec<LayerRow>,
    /// Every check with its verdict.
    pub checks: Vec<Check>,
    /// The validation's verdict.
    pub verdict: Verdict,
    /// True unless a check failed.
    pub pass: bool,
    /// Production time.
    pub time: f64,
    /// The case's seed.
    pub seed: u64,
    /// Moving particles (else the fixed lattice).
    pub moving: bool,
    /// Transverse box size W.
    pub width: f64,
    /// Distance L between the wall planes.
    pub length: f64,
    /// Mean kinetic temperature of the fluid over the production run (moving particles; 0 on
    /// the lattice).
    pub kinetic_temperature: f64,
    /// k_BT/m_0, the weight of the flow term in [`Channel::relative_excess`] (0 on the lattice).
    pub flow_scale: f64,
    /// φ of the lower and the upper wall.
    pub walls: (f64, f64),
    /// The Markdown table.
    pub table_markdown: String,
}

/// Run `validate giant-fluctuations` — the fixed lattice, or moving particles with `o.moving` —
/// and write `giant_fluctuations.{md,json,svg,png}` into `out`.
pub fn run(
    o: &GiantOptions,
    out: &Path,
    log: &mut (dyn FnMut(&str) + Send),
) -> Result<GiantReport, ValidateError> {
    let clock = std::time::Instant::now();
    let spacing = Resolution::FINE.spacing;
    let cells = o.width / spacing;
    if !(cells >= 10.0
        && (cells - cells.round()).abs() < 1e-9
        && (cells.round() as u64).is_multiple_of(2))
    {
        return Err(ValidateError::Config {
            case: "giant-fluctuations".into(),
            message: format!(
                "--width {} is not usable: the box's cross-section and the walls' distance W/2 \
                 must hold whole lattice spacings of {spacing}; give an even multiple of \
                 {spacing} of at least 50, such as 50 or 100",
                o.width
            ),
        });
    }
    let seed = 7001 + 1_000_000 * o.seed;
    let log = std::sync::Mutex::new(log);
    let mut say = |m: &str| (*log.lock().expect("no logger panics"))(m);
    let report = if o.moving {
        // Moving particles: one case on a pool of `o.threads` (7200 particles at W = 100).
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(o.threads.max(1))
            .build()
            .map_err(|e| ValidateError::Config {
                case: "giant-fluctuations".into(),
                message: format!("cannot start {} threads: {e}", o.threads),
            })?;
        pool.install(|| measure_moving(o, o.production(), o.relaxation(), seed, &mut say))?
    } else {
        // One case on a one-thread pool: 1300 particles gain nothing from a second thread,
        // and a pool's idle workers cost it dearly on a loaded machine.
        crate::run_jobs(&[()], 1, &|_| {
            measure(o, o.production(), seed, &mut |m| {
                (*log.lock().expect("no logger panics"))(m)
            })
        })?
        .pop()
        .expect("one job, one report")
    };
    let log = log.into_inner().expect("no logger panics");
    crate::write_report(
        out,
        "giant_fluctuations",
        &report.table_markdown,
        &report,
        "giant_fluctuations",
        (1100, 480),
        &GiantFigure {
            report: &report,
            channel: if o.moving {
                o.smoothed_channel()
            } else {
                o.channel()
            },
        },
    )?;
    log(&format!(
        "giant-fluctuations: done in {:.0} s",
        clock.elapsed().as_secs_f64()
    ));
    Ok(report)
}

/// The wave vectors of each class of [`CLASSES`] in a box of transverse size `width`.
fn class_vectors(width: f64) -> Vec<Vec<[f64; 3]>> {
    let k0 = 2.0 * PI / width;
    CLASSES
        .iter()
        .map(|&c| {
            members(c)
                .into_iter()
                .map(|[a, b]| [k0 * f64::from(a), k0 * f64::from(b), 0.0])
                .collect()
        })
        .collect()
}

/// The channel's config text and the lower wall plane, for `motion` ("fixed" or "moving").
fn case_text(o: &GiantOptions, motion: &str, dt: f64, steps: u64, seed: u64) -> String {
    let moving = motion == "moving";
    channel_text(
        Resolution::FINE,
        o.width,
        o.length(),
        if moving { 1.0 } else { 0.0 },
        o.walls,
        0.0,
        0.0,
        // The fixed lattice's pressure does nothing; the moving fluid runs at the Sec. VI
        // set-up's p_b = 0.
        if moving { 0.0 } else { 20.0 },
        SOLUTE,
        &run_text(motion, dt, steps, seed),
    )
}

/// Start the case with every fluid particle at the straight profile between the wall planes.
fn start_on_the_line(
    label: &str,
    cfg: &mesomix_config::RunConfig,
    o: &GiantOptions,
) -> Result<mesomix_run::runner::Run<'static>, ValidateError> {
    start(label, cfg, |ps| {
        for i in 0..ps.len() {
            if ps.kind[i] == Kind::Fluid {
                ps.phi[i] = o.line(ps.pos[i][2]);
            }
        }
    })
}

/// Run the fixed-lattice case for `production` time units with `seed` and judge it.
fn measure(
    o: &GiantOptions,
    production: f64,
    seed: u64,
    log: &mut (dyn FnMut(&str) + Send),
) -> Result<GiantReport, ValidateError> {
    let length = o.length();
    let n_relax = (T_RELAX / DT).round() as u64;
    let n_prod = ((production / DT).round() as u64) / SAMPLE_EVERY * SAMPLE_EVERY;
    let label = "giant-fluctuations";
    let cfg = case_config(label, &case_text(o, "fixed", DT, n_relax + n_prod, seed))?;
    let mut run = start_on_the_line(label, &cfg, o)?;
    let theory = LatticeChannel::from_sim(run.sim()).map_err(|message| ValidateError::Config {
        case: label.into(),
        message,
    })?;
    log(&format!(
        "giant-fluctuations: {} fluid layers of {}, relaxing {T_RELAX} then sampling {}",
        theory.z.len(),
        theory.per_layer,
        production
    ));
    advance(&mut run, label, n_relax, &mut |_, _| {})?;
    // Each fluid particle's layer, mass and phases for the wave vectors (fixed positions).
    let classes = class_vectors(o.width);
    let ps = run.sim().particles();
    let order = ps.indices_by_tag();
    let fluid: Vec<usize> = order
        .into_iter()
        .filter(|&i| ps.kind[i] == Kind::Fluid)
        .collect();
    let layer_of: Vec<usize> = fluid
        .iter()
        .map(|&i| {
            theory
                .z
                .iter()
                .position(|&z| (z - ps.pos[i][2]).abs() < 1e-6)
                .unwrap_or(0)
        })
        .collect();
    let phases: Vec<Vec<Vec<(f64, f64)>>> = classes
        .iter()
        .map(|vs| vs.iter().map(|k| phases_of(k, &fluid, ps)).collect())
        .collect();
    let nl = theory.z.len();
    let mut power: Vec<Vec<f64>> = vec![Vec::new(); CLASSES.len()];
    let mut layer_series: Vec<Vec<f64>> = vec![Vec::new(); nl];
    let mut step_phi = vec![0.0; fluid.len()];
    advance(&mut run, label, n_prod, &mut |sim, done| {
        if done <= n_relax || !(done - n_relax).is_multiple_of(SAMPLE_EVERY) {
            return;
        }
        let ps = sim.particles();
        // Fixed particles keep their storage order; by tag all the same.
        let order = ps.indices_by_tag();
        let mut fl = 0;
        for &i in &order {
            if ps.kind[i] == Kind::Fluid {
                step_phi[fl] = ps.phi[i];
                fl += 1;
            }
        }
        let mut sums = vec![0.0; nl];
        for (f, &l) in layer_of.iter().enumerate() {
            sums[l] += step_phi[f];
        }
        for (series, s) in layer_series.iter_mut().zip(sums) {
            series.push(s / theory.per_layer as f64);
        }
        for (series, class) in power.iter_mut().zip(&phases) {
            let p: f64 = class.iter().map(|ph| mode_power(ph, &step_phi)).sum();
            series.push(p / class.len() as f64);
        }
    })?;
    let m0 = run.sim().spec().solute.map_or(1.0, |s| s.molecule_mass);
    let mass = Resolution::FINE.mass;
    let layers: Vec<LayerRow> = (0..nl)
        .map(|l| {
            let tau = pooled_tau(&[&layer_series[l]]);
            let (mean, err) = mean_and_error(&layer_series[l], tau);
            LayerRow {
                z: theory.z[l],
                theory: theory.phi[l],
                measured: mean,
                stderr: err,
            }
        })
        .collect();
    let local_equilibrium: f64 = layers
        .iter()
        .map(|r| theory.per_layer as f64 * mass * m0 * r.measured * (1.0 - r.measured))
        .sum();
    let channel = o.channel();
    let time = n_prod as f64 * DT;
    let mut rows = Vec::new();
    for (c, vectors) in classes.iter().enumerate() {
        let measured = GiantRow::measured(c, vectors, &power[c], local_equilibrium, o, time);
        let lattice = |dt: f64| {
            theory
                .relative_excess(vectors[0], dt)
                .map_err(|message| ValidateError::Config {
                    case: label.into(),
                    message,
                })
        };
        let at_dt = lattice(DT)?;
        rows.push(GiantRow {
            reference: at_dt,
            lattice: Some(at_dt),
            lattice_continuous_time: Some(lattice(0.0)?),
            continuum: channel.relative_excess(measured.k, o.walls, 0.0, m0),
            ..measured
        });
    }
    // The excess to within the O(1/N) allowance; the mean profile against the lattice's steady
    // state: 1e-3 of Δφ allowed (the mean's O(1/N) shift by the noise's curvature), to catch 1 %.
    let judged = Judged::new(&rows, &layers, o, ALLOWANCE, 0.0, (1e-3, 1e-2));
    let header = format!(
        "Non-equilibrium solute fluctuations on a fixed lattice between Dirichlet walls \
         (φ = {} and {}, L = {length}, W = {}, m = 100, `generic`/`binomial`, Δt = {DT}, \
         {time} time units sampled after {T_RELAX}, seed {seed}): ⟨|a_k|²⟩ against local \
         equilibrium Σ m² var(φ̄_i), for k ∥ the walls.",
        o.walls.0, o.walls.1, o.width
    );
    Ok(judged.report(rows, layers, o, time, seed, (0.0, 0.0), &header))
}

/// Time step of the moving case: the Sec. VI set-up's (c = 5, h = 6).
const DT_MOVING: f64 = 0.05;
/// Samples of the moving case every this many steps (0.5 time units).
const SAMPLE_EVERY_MOVING: u64 = 10;

/// Allowance of the moving case's excess checks, beyond [`ALLOWANCE`]: this fraction of the
/// flow term. Its rates are the SPH operators' symbols in a uniform medium ([`Smoothing`]); the
/// particle fluid differs from that by its pair correlation and its conservative forces: the
/// SDPD viscous operator on sampled configurations is ≈ 4 % below the uniform symbol
/// (`validate structure-factor --motion moving`, R(k) against η k²/ρ at k = 2π/50 … 2π·√6/50),
/// while the long-time shear-wave decay is ≈ 4.5 % above it (`validate viscosity`: η with the
/// smoothing removed, 2.054 for 1.967); the solute operator, with no conservative part, should
/// sit ≈ 4 % below its symbol like the viscous one. F ∝ 1/(D_F (ν + D_F)) at Sc ≈ 1.9 turns
/// these into +6 % (D_F) and −3 % (ν) of the flow term.
const FLOW_ALLOWANCE: f64 = 0.1;

/// Run the moving case for `production` time units with `seed` and judge it: SDPD between
/// no-slip walls, the modes measured at the particles' current positions with δφ_i = φ_i −
/// φ̄(z_i), φ̄ the straight line between the wall planes, and held to the continuum theory
/// ([`Channel::relative_excess`] with k_BT = 1: the flow's term and the long-range one).
fn measure_moving(
    o: &GiantOptions,
    production: f64,
    relax: f64,
    seed: u64,
    log: &mut (dyn FnMut(&str) + Send),
) -> Result<GiantReport, ValidateError> {
    let length = o.length();
    let channel = o.channel();
    let classes = class_vectors(o.width);
    let n_relax = (relax / DT_MOVING).round() as u64;
    let n_prod =
        ((production / DT_MOVING).round() as u64) / SAMPLE_EVERY_MOVING * SAMPLE_EVERY_MOVING;
    let label = "giant-fluctuations (moving)";
    let cfg = case_config(
        label,
        &case_text(o, "moving", DT_MOVING, n_relax + n_prod, seed),
    )?;
    let mut run = start_on_the_line(label, &cfg, o)?;
    let m0 = run.sim().spec().solute.map_or(1.0, |s| s.molecule_mass);
    let kt = run.sim().spec().fluid.temperature;
    let smoothed = o.smoothed_channel();
    if smoothed.smoothing.map(|s| s.kernel) != Some(run.sim().spec().kernel) {
        return Err(ValidateError::Config {
            case: label.into(),
            message: "the case's kernel is not the one its theory's symbols are built for".into(),
        });
    }
    let lower = Resolution::FINE.wall();
    let line = |z: f64| o.line(z);
    // Bins one lattice spacing wide between the wall planes.
    let spacing = Resolution::FINE.spacing;
    let nl = (length / spacing).round() as usize;
    log(&format!(
        "giant-fluctuations: moving particles, W = {}, L = {length}, relaxing {relax:.0} then \
         sampling {production}",
        o.width
    ));
    advance(&mut run, label, n_relax, &mut |_, _| {})?;
    let mut power: Vec<Vec<f64>> = vec![Vec::new(); CLASSES.len()];
    let mut local: Vec<f64> = Vec::new();
    let mut layer_series: Vec<Vec<f64>> = vec![Vec::new(); nl];
    let mut temperature: Vec<f64> = Vec::new();
    let mut modes: Vec<Vec<(f64, f64)>> =
        classes.iter().map(|c| vec![(0.0, 0.0); c.len()]).collect();
    advance(&mut run, label, n_prod, &mut |sim, done| {
        if done <= n_relax || !(done - n_relax).is_multiple_of(SAMPLE_EVERY_MOVING) {
            return;
        }
        let ps = sim.particles();
        for class in modes.iter_mut() {
            class.fill((0.0, 0.0));
        }
        let (mut le, mut kinetic, mut fluid) = (0.0, 0.0, 0usize);
        let mut bins = vec![(0.0, 0usize); nl];
        // Tag order: the sums do not depend on where the particles are stored.
        for i in ps.indices_by_tag() {
            if ps.kind[i] != Kind::Fluid {
                continue;
            }
            let r = ps.pos[i];
            let mean = line(r[2]);
            let d = ps.mass[i] * (ps.phi[i] - mean);
            le += ps.mass[i] * m0 * mean * (1.0 - mean);
            kinetic += ps.mass[i] * ps.vel[i].iter().map(|v| v * v).sum::<f64>();
            fluid += 1;
            let b = (((r[2] - lower) / spacing).floor().max(0.0) as usize).min(nl - 1);
            bins[b].0 += ps.phi[i] - mean;
            bins[b].1 += 1;
            for (class, ks) in modes.iter_mut().zip(&classes) {
                for (a, k) in class.iter_mut().zip(ks) {
                    let (s, c) = (k[0] * r[0] + k[1] * r[1]).sin_cos();
                    a.0 += d * c;
                    a.1 += d * s;
                }
            }
        }
        for (series, class) in power.iter_mut().zip(&modes) {
            let p: f64 = class.iter().map(|a| a.0 * a.0 + a.1 * a.1).sum();
            series.push(p / class.len() as f64);
        }
        local.push(le);
        temperature.push(kinetic / (3.0 * fluid.max(1) as f64));
        for (series, (sum, n)) in layer_series.iter_mut().zip(bins) {
            if n > 0 {
                series.push(sum / n as f64);
            }
        }
    })?;
    let layers: Vec<LayerRow> = (0..nl)
        .map(|l| {
            let tau = pooled_tau(&[&layer_series[l]]);
            let (mean, err) = mean_and_error(&layer_series[l], tau);
            // The deviation from the line at the particles' own heights, shown at the bin's
            // centre (within a bin next to a wall the particles do not sit evenly).
            let z = lower + (l as f64 + 0.5) * spacing;
            LayerRow {
                z,
                theory: line(z),
                measured: line(z) + mean,
                stderr: err,
            }
        })
        .collect();
    let local_equilibrium = local.iter().sum::<f64>() / local.len().max(1) as f64;
    let kinetic_temperature = temperature.iter().sum::<f64>() / temperature.len().max(1) as f64;
    let time = n_prod as f64 * DT_MOVING;
    let mut rows = Vec::new();
    for (c, vectors) in classes.iter().enumerate() {
        let measured = GiantRow::measured(c, vectors, &power[c], local_equilibrium, o, time);
        let k = measured.k;
        let long_range = channel.relative_excess(k, o.walls, 0.0, m0);
        let total = smoothed.relative_excess(k, o.walls, kt, m0);
        rows.push(GiantRow {
            reference: total,
            continuum: long_range,
            flow: total - long_range,
            flow_continuum: channel.relative_excess(k, o.walls, kt, m0) - long_range,
            ..measured
        });
    }
    // The profile of moving particles between walls: 0.5 % of Δφ allowed (the walls' layering
    // and effective planes; `validate diffusion-walls --motion moving` measures its steady
    // profile within that), to catch 2 %.
    let judged = Judged::new(&rows, &layers, o, ALLOWANCE, FLOW_ALLOWANCE, (5e-3, 2e-2));
    let header = format!(
        "Non-equilibrium solute fluctuations of moving particles (SDPD, η = 1.9, ρ = 0.8, c = 5) \
         between no-slip Dirichlet walls (φ = {} and {}, L = {length}, W = {}, m = 100, \
         `generic`/`binomial`, Δt = {DT_MOVING}, {time} time units sampled after {relax:.0}, \
         seed {seed}; kinetic temperature {kinetic_temperature:.4}): ⟨|a_k|²⟩ at the particles' \
         positions, δφ_i = φ_i − φ̄(z_i), against local equilibrium Σ m² var(φ̄(z_i)), for k ∥ \
         the walls; the reference is the linear theory's flow term k_BT g² F(k), its rates with \
         the SPH operators' symbols, plus the continuum's long-range term −m_0 g² H(k).",
        o.walls.0, o.walls.1, o.width
    );
    Ok(judged.report(
        rows,
        layers,
        o,
        time,
        seed,
        (kinetic_temperature, kt / m0),
        &header,
    ))
}

/// The checks of one run: each class's excess against its reference, each layer's mean against
/// the steady profile.
struct Judged {
    excess: Vec<Check>,
    profile: Vec<Check>,
    verdict: Verdict,
}

impl Judged {
    /// Excess checks: |excess − reference| ≤ `allowance` + `flow_share` |flow term| + q σ, to
    /// catch half the reference beyond the allowance; profile checks (deviation / Δφ) with
    /// `(allowance, resolve)`.
    fn new(
        rows: &[GiantRow],
        layers: &[LayerRow],
        o: &GiantOptions,
        allowance: f64,
        flow_share: f64,
        profile: (f64, f64),
    ) -> Self {
        let mut excess: Vec<Check> = rows
            .iter()
            .map(|r| {
                let allow = allowance + flow_share * r.flow.abs();
                Check::new(
                    format!("excess k = (2π/W)({}, {})", r.class[0], r.class[1]),
                    r.excess - r.reference,
                    r.excess_stderr,
                    allow,
                    allow + 0.5 * r.reference.abs(),
                    ErrorSource::Series,
                )
            })
            .collect();
        let dphi = o.profile_scale();
        let mut profile: Vec<Check> = layers
            .iter()
            .map(|r| {
                Check::new(
                    format!("mean φ at z = {}", r.z),
                    (r.measured - r.theory) / dphi,
                    r.stderr / dphi,
                    profile.0,
                    profile.1,
                    ErrorSource::Series,
                )
            })
            .collect();
        let verdict = judge(&mut [&mut excess, &mut profile]);
        Self {
            excess,
            profile,
            verdict,
        }
    }

    /// The report with its table.
    #[allow(clippy::too_many_arguments)]
    fn report(
        self,
        rows: Vec<GiantRow>,
        layers: Vec<LayerRow>,
        o: &GiantOptions,
        time: f64,
        seed: u64,
        (kinetic_temperature, kt_over_m0): (f64, f64),
        header: &str,
    ) -> GiantReport {
        let summary_line = summary(self.verdict, &[&self.excess, &self.profile]);
        let checks: Vec<Check> = self.excess.into_iter().chain(self.profile).collect();
        let table_markdown = table(header, &rows, &layers, &checks, &summary_line);
        GiantReport {
            pass: self.verdict != Verdict::Fail,
            verdict: self.verdict,
            rows,
            layers,
            checks,
            time,
            seed,
            moving: o.moving,
            width: o.width,
            length: o.length(),
            kinetic_temperature,
            flow_scale: if o.moving { kt_over_m0 } else { 0.0 },
            walls: o.walls,
            table_markdown,
        }
    }
}

/// (m_i cos k·r_i, m_i sin k·r_i) of the fluid particles `fluid` (fixed positions).
fn phases_of(k: &[f64; 3], fluid: &[usize], ps: &Particles) -> Vec<(f64, f64)> {
    fluid
        .iter()
        .map(|&i| {
            let kr = k[0] * ps.pos[i][0] + k[1] * ps.pos[i][1] + k[2] * ps.pos[i][2];
            (ps.mass[i] * kr.cos(), ps.mass[i] * kr.sin())
        })
        .collect()
}

/// |a_k|² = |Σ_i m_i φ_i e^{ik·r_i}|² from the phases of [`phases_of`]: for k ∥ the walls on the
/// box's reciprocal lattice, each complete layer's mean drops out, so φ_i stands for δφ_i.
fn mode_power(phases: &[(f64, f64)], phi: &[f64]) -> f64 {
    let (mut re, mut im) = (0.0, 0.0);
    for (&(c, s), &v) in phases.iter().zip(phi) {
        re += c * v;
        im += s * v;
    }
    re * re + im * im
}

/// The Markdown table of the run: `header`, the mode classes, the profile, the verdict.
fn table(
    header: &str,
    rows: &[GiantRow],
    layers: &[LayerRow],
    checks: &[Check],
    summary: &str,
) -> String {
    let pct = |x: Option<f64>| x.map_or("—".to_owned(), |v| format!("{:+.2} %", 100.0 * v));
    let mut t = format!(
        "{header}\n\n\
         | k / (2π/W) | modes | k | kL | measured excess | reference | lattice theory (Δt) | Δt → 0 | \
         continuum −g²H(k) | flow term (SPH symbols) | flow term (continuum) | held to | relaxations | pass |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for (r, c) in rows.iter().zip(checks) {
        let _ = writeln!(
            t,
            "| ({}, {}) | {} | {:.4} | {:.2} | {:+.2} % ± {:.2} | {:+.2} % | {} | {} | {:+.2} % | {:+.2} % | {:+.2} % | ±{:.2} % | {:.0} | {} |",
            r.class[0],
            r.class[1],
            r.modes,
            r.k,
            r.kl,
            100.0 * r.excess,
            100.0 * r.excess_stderr,
            100.0 * r.reference,
            pct(r.lattice),
            pct(r.lattice_continuous_time),
            100.0 * r.continuum,
            100.0 * r.flow,
            100.0 * r.flow_continuum,
            100.0 * c.bound,
            r.relaxations,
            c.verdict.word()
        );
    }
    t.push_str("\n| z | φ̄ (steady state) | measured | pass |\n|---|---|---|---|\n");
    for (r, c) in layers.iter().zip(&checks[rows.len()..]) {
        let _ = writeln!(
            t,
            "| {} | {:.5} | {:.5} ± {:.5} | {} |",
            r.z,
            r.theory,
            r.measured,
            r.stderr,
            c.verdict.word()
        );
    }
    let _ = writeln!(t, "\n{summary}");
    t
}

/// The figure: measured excess against k with the lattice theory and the continuum curve.
struct GiantFigure<'a> {
    report: &'a GiantReport,
    channel: Channel,
}

impl Figure for GiantFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let rows = &self.report.rows;
        let kmax = rows.iter().map(|r| r.k).fold(0.0, f64::max) * 1.15;
        let ch = self.channel;
        // The continuum curve from half the first k (it falls to −(Δφ)²/(12⟨φ̄(1−φ̄)⟩) at k → 0).
        let k_first = rows.iter().map(|r| r.k).fold(f64::INFINITY, f64::min) * 0.5;
        // With flow (k_BT/m_0 > 0) each point costs a mode sum: fewer points.
        let scale = self.report.flow_scale;
        let points = if scale > 0.0 { 48 } else { 200 };
        let curve: Vec<(f64, f64)> = (0..=points)
            .map(|i| {
                let k = k_first + (kmax - k_first) * f64::from(i) / f64::from(points);
                (
                    k,
                    100.0 * ch.relative_excess(k, self.report.walls, scale, 1.0),
                )
            })
            .collect();
        let low = rows
            .iter()
            .map(|r| (100.0 * (r.excess - 2.0 * r.excess_stderr)).min(100.0 * r.reference))
            .chain(curve.iter().map(|p| p.1))
            .fold(0.0, f64::min)
            * 1.1;
        let high = rows
            .iter()
            .map(|r| 100.0 * (r.excess + 2.0 * r.excess_stderr))
            .fold(1.0, f64::max);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "φ fluctuations between walls at φ = {} and {}: ⟨|a_k|²⟩ / local equilibrium − 1",
                    self.report.walls.0, self.report.walls.1
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..kmax, low..high)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("k (parallel to the walls)")
            .y_desc("excess [%]")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(curve, PALETTE[2].stroke_width(2)))
            .map_err(|x| e(&x))?
            .label(if scale > 0.0 {
                "g² (k_BT F(k) − m_0 H(k)) / (m_0 ∫φ̄(1−φ̄)), F with the SPH symbols"
            } else {
                "continuum, −g² H(k) / ∫φ̄(1−φ̄)"
            })
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], PALETTE[2].stroke_width(2)));
        chart
            .draw_series(rows.iter().filter_map(|r| {
                r.lattice
                    .map(|v| Cross::new((r.k, 100.0 * v), 6, PALETTE[1].stroke_width(2)))
            }))
            .map_err(|x| e(&x))?
            .label("lattice theory (the scheme's linear model)")
            .legend(|(x, y)| Cross::new((x + 10, y), 5, PALETTE[1].stroke_width(2)));
        draw_error_bars(
            &mut chart,
            rows.iter()
                .map(|r| (r.k, 100.0 * r.excess, 100.0 * r.excess_stderr)),
            PALETTE[0],
            "measured (±1σ)",
        )?;
        draw_legend_at(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    }
}

/// The n-th no-slip Stokes mode of the channel that is even about its centre:
/// w(s) ∝ cos(λs) − cos(λL/2) cosh(ks)/cosh(kL/2) for −L/2 ≤ s ≤ L/2, with λ the n-th root of
/// λ tan(λL/2) = −k tanh(kL/2) (the condition ∂_s w = 0 at the walls).
struct EvenStokesMode {
    k: f64,
    lambda: f64,
    half: f64,
    cos_half: f64,
}

impl EvenStokesMode {
    fn new(k: f64, l: f64, n: usize) -> Self {
        let half = 0.5 * l;
        let c = k * half * (k * half).tanh();
        // x = λL/2 solves x sin x + c cos x = 0 in ((n − ½)π, nπ), where it changes sign.
        let f = |x: f64| x * x.sin() + c * x.cos();
        let (mut lo, mut hi) = ((n as f64 - 0.5) * PI, n as f64 * PI);
        let flo = f(lo);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if (f(mid) > 0.0) == (flo > 0.0) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let x = 0.5 * (lo + hi);
        Self {
            k,
            lambda: x / half,
            half,
            cos_half: x.cos(),
        }
    }

    /// (w, ∂_s w) at s, unnormalised; cosh(ks)/cosh(kL/2) evaluated without overflow.
    fn value(&self, s: f64) -> (f64, f64) {
        let (k, l) = (self.k, self.lambda);
        let e = (-2.0 * k * s.abs()).exp();
        let scale = (k * (s.abs() - self.half)).exp() / (1.0 + (-2.0 * k * self.half).exp());
        let cosh_ratio = scale * (1.0 + e);
        let sinh_ratio = s.signum() * scale * (1.0 - e);
        let w = (l * s).cos() - self.cos_half * cosh_ratio;
        let dw = -l * (l * s).sin() - self.cos_half * k * sinh_ratio;
        (w, dw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CHANNEL: Channel = Channel {
        length: 50.0,
        nu: 2.375,
        diffusivity: 1.25,
        smoothing: None,
    };

    #[test]
    fn the_stokes_modes_meet_the_no_slip_conditions() {
        for kl in [0.5, 6.0, 60.0] {
            let k = kl / CHANNEL.length;
            for n in 1..6 {
                let m = EvenStokesMode::new(k, CHANNEL.length, n);
                let (w0, _) = m.value(0.0);
                let (w, dw) = m.value(0.5 * CHANNEL.length);
                // w and ∂w vanish at the wall relative to the mode's size.
                assert!(w.abs() < 1e-12 * w0.abs().max(1.0), "kL {kl} n {n}: w {w}");
                assert!(dw.abs() < 1e-9 * m.lambda, "kL {kl} n {n}: dw {dw}");
            }
        }
    }

    /// For kL ≫ 1 the walls' boundary layers (1/k for the velocity, the Dirichlet layer for φ)
    /// cover a fraction ~1/(kL) of the channel: the response tends to the bulk k⁻⁴ law. The
    /// deficit shrinks like 1/(kL) (tested: it halves, within 25 %, from kL = 40 to 80).
    #[test]
    fn far_above_the_cut_off_the_response_is_the_bulk_k_to_the_minus_four() {
        let deficit = |kl: f64| {
            let k = kl / CHANNEL.length;
            let modes = (3.0 * kl / PI) as usize + 40;
            1.0 - CHANNEL.response(k, modes) / CHANNEL.bulk(k)
        };
        let (d40, d80) = (deficit(40.0), deficit(80.0));
        assert!(d40 > 0.0 && d40 < 0.25, "deficit at kL = 40: {d40}");
        let ratio = d40 / d80;
        assert!(
            (ratio - 2.0).abs() < 0.5,
            "deficits {d40}, {d80}: ratio {ratio}"
        );
    }

    /// Below the cut-off the walls suppress it: v_z must vanish at both walls and φ is pinned
    /// there, so the response falls far below the bulk law as kL → 0.
    #[test]
    fn below_the_cut_off_the_walls_suppress_the_response() {
        let r = |kl: f64| {
            let k = kl / CHANNEL.length;
            CHANNEL.response(k, 60) / CHANNEL.bulk(k)
        };
        assert!(r(1.0) < 0.01, "kL = 1: {}", r(1.0));
        assert!(r(1.0) < r(3.0) && r(3.0) < r(10.0));
    }

    /// The truncated mode sums have converged at the default count.
    #[test]
    fn the_mode_sums_converge() {
        let k = 2.0 * PI / 50.0;
        let (a, b) = (CHANNEL.response(k, 40), CHANNEL.response(k, 80));
        assert!((a / b - 1.0).abs() < 1e-4, "{a} vs {b}");
    }
}

#[cfg(test)]
mod lattice_tests {
    use super::*;

    const GENERIC: &str = "[concentration]\nscheme = \"generic\"\nentropy = \"binomial\"\n";
    const PAPER: &str = "[concentration]\nscheme = \"paper\"\nentropy = \"stirling\"\n";

    fn lattice(res: Resolution, l: f64, phi: (f64, f64), solute: &str) -> LatticeChannel {
        let text = channel_text(
            res,
            50.0,
            l,
            0.0,
            phi,
            0.0,
            0.0,
            20.0,
            solute,
            &run_text("fixed", 0.1, 10, 1),
        );
        let cfg = case_config("test", &text).unwrap();
        let run = start("test", &cfg, |ps| {
            for i in 0..ps.len() {
                if ps.kind[i] == Kind::Fluid {
                    ps.phi[i] = phi.0;
                }
            }
        })
        .unwrap();
        LatticeChannel::from_sim(run.sim()).unwrap()
    }

    /// With the walls at the fluid's φ there is no gradient: the linear model must give local
    /// equilibrium at every k (the pair noise and drift in detailed balance, the
    /// walls' β in both), which tests A, Q and the Lyapunov solve together.
    #[test]
    fn a_channel_without_gradient_is_in_local_equilibrium_at_every_k() {
        let lat = lattice(Resolution::FINE, 25.0, (0.3, 0.3), PAPER);
        let k0 = 2.0 * PI / 50.0;
        for (a, b) in [(1, 0), (1, 1), (2, 1), (4, 0)] {
            let e = lat
                .relative_excess([k0 * a as f64, k0 * b as f64, 0.0], 0.0)
                .unwrap();
            assert!(e.abs() < 1e-9, "({a}, {b}): excess {e:e}");
        }
        // GENERIC: the same up to the walls' O(1/N) Itô offset of the mean (φ̄ = 0.30204 next to
        // walls at 0.3), which leaves −0.09 %.
        let lat = lattice(Resolution::FINE, 25.0, (0.3, 0.3), GENERIC);
        let e = lat.relative_excess([k0, 0.0, 0.0], 0.0).unwrap();
        assert!(e.abs() < 2e-3, "GENERIC: excess {e:e}");
    }

    /// The lattice theory and the continuum one are derived independently (pair sums on the
    /// lattice; Dirichlet modes and a closed form); refining the lattice at fixed L must bring the
    /// first to the second. m = 100 (5 layers) is 3.2 % of local equilibrium off at k = 2π/W,
    /// m = 12.5 (10 layers) 1.3 %; the next halving, m = 1.5625, gives 0.45 % (17 s, not run here).
    #[test]
    fn the_lattice_theory_tends_to_the_continuum_as_the_lattice_is_refined() {
        let ch = Channel {
            length: 25.0,
            nu: 2.375,
            diffusivity: 1.25,
            smoothing: None,
        };
        let fine = Resolution {
            mass: 12.5,
            spacing: 2.5,
            h: 3.0,
            wall_layers: 3,
        };
        let coarse = lattice(Resolution::FINE, 25.0, (0.1, 0.9), PAPER);
        let fine = lattice(fine, 25.0, (0.1, 0.9), PAPER);
        let k0 = 2.0 * PI / 50.0;
        for n in [1.0, 2.0] {
            let k = [k0 * n, 0.0, 0.0];
            let c = ch.relative_excess(k[0], (0.1, 0.9), 0.0, 1.0);
            let d_coarse = coarse.relative_excess(k, 0.0).unwrap() - c;
            let d_fine = fine.relative_excess(k, 0.0).unwrap() - c;
            assert!(
                d_fine.abs() < 0.5 * d_coarse.abs() && d_fine.abs() < 0.015,
                "k = {n} × 2π/W: continuum {c}, lattice off by {d_coarse} (m = 100), {d_fine} (m = 12.5)"
            );
        }
    }

    /// The GENERIC drift is nonlinear, and the fluctuations shift the mean profile by O(1/N):
    /// the near-wall layers sit closer to the walls' values than the deterministic zero of the
    /// drift (measured: 0.17868 ± 0.00011 and 0.82149 ± 0.00011 at z = 22.5 and 42.5 in 16000
    /// time units, against 0.17869 and 0.82131 with the shift, 0.18070 and 0.81930 without).
    /// The `paper` drift is linear: no shift, and its profile is antisymmetric about ½.
    #[test]
    fn the_generic_profile_carries_the_fluctuation_shift_and_the_paper_one_none() {
        let paper = lattice(Resolution::FINE, 25.0, (0.1, 0.9), PAPER);
        let generic = lattice(Resolution::FINE, 25.0, (0.1, 0.9), GENERIC);
        let n = paper.phi.len();
        for l in 0..n {
            assert!((paper.phi[l] + paper.phi[n - 1 - l] - 1.0).abs() < 1e-9);
        }
        assert!(generic.phi[0] < paper.phi[0] - 1e-3, "{:?}", generic.phi);
        assert!(
            generic.phi[n - 1] > paper.phi[n - 1] + 1e-3,
            "{:?}",
            generic.phi
        );
    }

    /// A short run (2000 time units, ~20 s): no check fails, and the mean profile — resolved
    /// at this length, σ ≈ 3×10⁻⁴ — is judged and passes against the lattice theory with the
    /// fluctuation shift (without it the near-wall layers are ~7σ off).
    #[test]
    fn a_short_run_passes_and_resolves_the_profile() {
        let report = measure(&GiantOptions::default(), 2000.0, 17, &mut |_| {}).unwrap();
        assert!(report.pass, "{}", report.table_markdown);
        let profile = &report.checks[report.rows.len()..];
        assert!(
            profile.iter().all(|c| c.verdict == Verdict::Pass),
            "{}",
            report.table_markdown
        );
    }

    /// Moving particles between walls at the same φ: no gradient, so every mode of φ at the
    /// particles' current positions is at local equilibrium (the flow and long-range terms both
    /// carry g²). Each class's excess must lie within the 1 % allowance + 3σ of 0, and so must
    /// their mean weighted by 1/σ² (σ from the run's own series; over the seven tests a false
    /// failure ~2 %), whose σ must be ≤ 8 %: small enough to catch a factor in the modes'
    /// normalisation or the mean profile left in them. The profile is not asserted: at this
    /// length (8 relaxation times of the channel's slowest mode) its per-bin τ_int errors are
    /// rough.
    #[test]
    fn moving_particles_without_gradient_are_at_local_equilibrium_at_every_k() {
        let o = GiantOptions {
            moving: true,
            walls: (0.5, 0.5),
            ..GiantOptions::default()
        };
        let report = measure_moving(&o, 400.0, 100.0, 23, &mut |_| {}).unwrap();
        let (mut sum, mut weight) = (0.0, 0.0);
        for r in &report.rows {
            assert_eq!(r.reference, 0.0);
            assert!(
                r.excess.abs() <= 0.01 + 3.0 * r.excess_stderr,
                "{}",
                report.table_markdown
            );
            sum += r.excess / r.excess_stderr.powi(2);
            weight += 1.0 / r.excess_stderr.powi(2);
        }
        let (pooled, sigma) = (sum / weight, weight.sqrt().recip());
        assert!(sigma < 0.08, "σ {sigma}\n{}", report.table_markdown);
        assert!(
            pooled.abs() <= 0.01 + 3.0 * sigma,
            "pooled excess {pooled} ± {sigma}\n{}",
            report.table_markdown
        );
        assert!(
            (report.kinetic_temperature - 1.0).abs() < 0.05,
            "{}",
            report.table_markdown
        );
    }

    /// The symbols' small-K expansions, derived from 1 − sin x/x = x²/6 − x⁴/120 + … and
    /// J₂(x) = x²/30 − x⁴/840 + … with ∫ d³r F r² = 3 and ∫ d³r F r⁴ = 5 ⟨r²⟩_W (by parts):
    /// s_D = 1 − K² ⟨r²⟩_W / 12, s_ν = 1 − 5 K² ⟨r²⟩_W (a/120 + b/840) (η = 1), ⟨r²⟩_W the
    /// kernel's second moment, computed here from W itself, not from F. At Kh = 0.05 the next
    /// order is ~10⁻⁵ of the deficit's 10⁻³ of the symbol.
    #[test]
    fn the_sph_symbols_expand_as_the_kernels_second_moment_says() {
        for kernel in KernelKind::ALL {
            let sm = Smoothing {
                kernel,
                h: 6.0,
                bulk_over_shear: 0.9 / 1.9,
            };
            let n = 20000;
            let dr = kernel.support(6.0) / n as f64;
            let r2: f64 = (0..n)
                .map(|i| {
                    let r = (i as f64 + 0.5) * dr;
                    4.0 * PI * r.powi(4) * kernel.w(r, 6.0) * dr
                })
                .sum();
            let k = 0.05 / 6.0;
            let d = (1.0 - sm.diffusion(k)) / (k * k);
            assert!(
                (d / (r2 / 12.0) - 1.0).abs() < 2e-3,
                "{kernel:?}: {d} vs {}",
                r2 / 12.0
            );
            let (a, b) = (5.0 / 3.0 - 0.9 / 1.9, 5.0 * (0.9 / 1.9 + 1.0 / 3.0));
            let want = 5.0 * r2 * (a / 120.0 + b / 840.0);
            let v = (1.0 - sm.viscous(k)) / (k * k);
            assert!((v / want - 1.0).abs() < 2e-3, "{kernel:?}: {v} vs {want}");
            // Both weaken monotonically over the channel's k range.
            let (s1, s2) = (sm.diffusion(0.3), sm.diffusion(0.5));
            assert!(1.0 > s1 && s1 > s2 && s2 > 0.3, "{s1} {s2}");
        }
    }
}
