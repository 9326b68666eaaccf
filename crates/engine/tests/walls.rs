//! Walls (MODEL §6): Dirichlet φ between two walls against the exact series, Couette and
//! Poiseuille flow in the large-mass limit against their analytic profiles, the solute balance
//! through the walls, no penetration, and thread-count independence with walls.

use mesomix_engine::geometry::SimBox;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::*;

/// Lattice spacing (m = 100, ρ = 0.8) and smoothing length of the paper's fine particles.
const A: f64 = 5.0;
const H: f64 = 6.0;
/// Wall thickness: four layers (20 ≥ support 12).
const WALL: f64 = 20.0;

/// A slab lattice along z over the full transverse width `w`.
fn slab(w: f64, z0: f64, z1: f64, phi: f64, wall: Option<WallSpec>) -> LatticeSpec {
    let n = |l: f64| (l / A).round() as usize;
    LatticeSpec {
        lo: [0.0, 0.0, z0],
        hi: [w, w, z1],
        cells: [n(w), n(w), n(z1 - z0)],
        mass: 100.0,
        phi,
        velocity: InitialVelocity::Zero,
        smoothing_length: H,
        alternate_mass: None,
        arrangement: Default::default(),
        wall,
    }
}

/// A channel: walls z < 20 and z > 20 + l, fluid between, box w × w × (l + 40), periodic x, y.
/// The lower wall has φ = `phi_lo` and velocity 0, the upper one `phi_hi` and `u_hi`.
fn channel(w: f64, l: f64, phi_lo: f64, phi_hi: f64, u_hi: f64, motion: Motion) -> SimSpec {
    let top = WALL + l;
    let wall = |plane: f64, side: f64, u: f64| WallSpec {
        axis: 2,
        plane,
        fluid_side: side,
        velocity: [u, 0.0, 0.0],
    };
    SimSpec {
        sim_box: SimBox::new([w, w, top + WALL], [true, true, false]),
        kernel: KernelKind::CubicSpline,
        fluid: FluidParams {
            temperature: 0.0,
            molecule_mass: 1.0,
            diffusivity: 1.0,
            shear_viscosity: 1.9,
            bulk_viscosity: 0.9,
            eos: Eos::default(),
            body_force: [0.0; 3],
        },
        solute: Some(SoluteParams {
            scheme: Scheme::Paper,
            entropy: Entropy::Stirling,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Substep { max_depth: 30 },
            antithetic: false,
        }),
        lattices: vec![
            slab(w, 0.0, WALL, phi_lo, Some(wall(WALL, 1.0, 0.0))),
            slab(w, WALL, top, phi_lo, None),
            slab(w, top, top + WALL, phi_hi, Some(wall(top, -1.0, u_hi))),
        ],
        run: RunParams {
            motion,
            dt: 1.0,
            seed: 11,
            integrator: Integrator::default(),
            solute_integrator: SoluteIntegrator::default(),
        },
        neighbour: NeighbourParams::default(),
        walls: WallParams::default(),
        smoothing: Default::default(),
        interfaces: Vec::new(),
    }
}

/// MODEL §9: φ(ξ, t) = φ_lo + Δφ ξ + (2Δφ/π) Σ ((−1)ⁿ/n) sin(nπξ) exp(−n²π² D_F t/L²) for a fluid
/// initially at φ_lo with the upper wall at φ_lo + Δφ from t = 0.
fn exact_profile(xi: f64, t: f64, phi_lo: f64, dphi: f64, l: f64, d_f: f64) -> f64 {
    let mut s = 0.0;
    for n in 1..2000 {
        let nf = n as f64;
        let decay = (-(nf * std::f64::consts::PI).powi(2) * d_f * t / (l * l)).exp();
        if decay < 1e-17 {
            break;
        }
        let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
        s += sign / nf * (nf * std::f64::consts::PI * xi).sin() * decay;
    }
    phi_lo + dphi * xi + 2.0 * dphi / std::f64::consts::PI * s
}

/// Per-layer (z) means of φ over fluid particles: (z, mean φ).
fn layer_means(sim: &Simulation) -> Vec<(f64, f64)> {
    let ps = sim.particles();
    let mut layers: std::collections::BTreeMap<i64, (f64, f64, usize)> = Default::default();
    for i in ps.fluid_indices() {
        let z = ps.pos[i][2];
        let e = layers.entry((z * 1000.0).round() as i64).or_default();
        e.0 += z;
        e.1 += ps.phi[i];
        e.2 += 1;
    }
    layers
        .values()
        .map(|&(z, phi, n)| (z / n as f64, phi / n as f64))
        .collect()
}

#[test]
fn deterministic_diffusion_between_dirichlet_walls_follows_the_exact_series() {
    // MODEL §9 at one resolution on a fixed lattice (the paper's Sec. VI geometry, 15 wide instead
    // of 50: the problem is one-dimensional). Noise off (m_0 → 0 makes G_ij → 0), so the only
    // error is the discretisation; MODEL §6 measured RMS/Δφ = 0.33 %, 0.35 %, 0.22 % at
    // t = 500, 1000, 5000 with β_max = 3 at Δt = 1. Held to 0.5 % (the issue asks 1 %).
    let l = 160.0;
    let mut spec = channel(15.0, l, 0.4, 0.6, 0.0, Motion::Fixed);
    if let Some(s) = spec.solute.as_mut() {
        s.molecule_mass = 1e-30;
    }
    let mut sim = Simulation::new(spec).unwrap();
    let solute0 = sim.particles().solute();
    let d_f = 1.0 / 0.8;
    let mut t = 0.0;
    for check in [500.0, 1000.0, 5000.0, 20000.0] {
        while t < check - 1e-9 {
            sim.step().unwrap();
            t += 1.0;
        }
        let layers = layer_means(&sim);
        assert_eq!(layers.len(), 32);
        let rms = (layers
            .iter()
            .map(|&(z, phi)| (phi - exact_profile((z - WALL) / l, t, 0.4, 0.2, l, d_f)).powi(2))
            .sum::<f64>()
            / layers.len() as f64)
            .sqrt();
        eprintln!("t = {t}: RMS/Δφ = {:.3} %", 100.0 * rms / 0.2);
        assert!(rms / 0.2 < 0.005, "t = {t}: RMS/Δφ = {}", rms / 0.2);
        if check == 20000.0 {
            // Steady state: linear, slope Δφ/L within 1 % (least squares over the layers).
            let n = layers.len() as f64;
            let (mz, mp) = layers
                .iter()
                .fold((0.0, 0.0), |a, &(z, p)| (a.0 + z / n, a.1 + p / n));
            let sxy: f64 = layers.iter().map(|&(z, p)| (z - mz) * (p - mp)).sum();
            let sxx: f64 = layers.iter().map(|&(z, _)| (z - mz).powi(2)).sum();
            let slope = sxy / sxx;
            eprintln!("steady slope {slope:.6e} vs {:.6e}", 0.2 / l);
            assert!((slope / (0.2 / l) - 1.0).abs() < 0.01, "slope {slope}");
        }
    }
    // Σ m φ changes by exactly the solute that came through the walls.
    let balance = sim.particles().solute() - solute0 - sim.solute_through_walls();
    assert!(sim.solute_through_walls() > 0.0);
    assert!(balance.abs() < 1e-11 * solute0, "balance {balance:e}");
}

#[test]
fn couette_flow_is_linear_between_the_walls_with_no_slip() {
    couette(WallParams::default().beta_max_velocity, 0.02);
}

fn couette(beta_max: f64, tol: f64) {
    // Large-mass limit (T = 0): upper wall at U = 0.1 along x, steady u(z) = U (z − 20)/L.
    // L = 40: slowest viscous mode τ = L² ρ/(η π²) = 68; 600 time units leave e^{-9} of it.
    let (l, u) = (40.0, 0.1);
    let mut spec = channel(15.0, l, 0.5, 0.5, u, Motion::Moving);
    spec.solute = None;
    spec.run.dt = 0.05;
    // p_b = 0: with Morris's p = c²ρ (p_b = c²ρ_0) the particle arrangement is elastic under
    // shear (docs/validation.md, viscosity) and a T = 0 lattice between walls rings instead of
    // flowing.
    spec.fluid.eos.background_pressure = 0.0;
    spec.walls.beta_max_velocity = beta_max;
    let mut sim = Simulation::new(spec).unwrap();
    for _ in 0..12000 {
        sim.step().unwrap();
    }
    assert_eq!(sim.counters().wall_crossings, 0);
    let ps = sim.particles();
    let mut worst: f64 = 0.0;
    for i in ps.fluid_indices() {
        let z = ps.pos[i][2];
        let want = u * (z - WALL) / l;
        worst = worst.max((ps.vel[i][0] - want).abs() / u);
    }
    eprintln!("Couette: worst |u − U z/L|/U = {:.3} %", 100.0 * worst);
    assert!(worst < tol, "Couette deviation {worst}");
}

#[test]
fn poiseuille_flow_is_parabolic_with_no_slip() {
    poiseuille(WallParams::default().beta_max_velocity, 0.02);
}

fn poiseuille(beta_max: f64, tol: f64) {
    // Body force g along x between resting walls, with fluctuations (k_BT = 1, m = 100):
    // u(z) = g/(2ν) (z − 20)(20 + L − z), ν = η/ρ = 2.375, L = 40, u_max = 0.84 (Mach 0.17).
    // (In the large-mass limit on the simple-cubic lattice the SDPD viscosity is 4–6 % off the
    // continuum one, see `validate::flow`; the melted, fluctuating fluid has the continuum η.)
    // τ = L²/(ν π²) = 68: develop 300, average 600. Slabs 5 wide; per-slab standard error from
    // the autocorrelation of the slab mean; held to tol + 3σ.
    let l = 40.0;
    let g = 1e-2;
    let mut spec = channel(25.0, l, 0.5, 0.5, 0.0, Motion::Moving);
    spec.solute = None;
    spec.run.dt = 0.05;
    spec.fluid.temperature = 1.0;
    spec.fluid.eos.background_pressure = 0.0;
    spec.walls.beta_max_velocity = beta_max;
    spec.walls.repulsion_range = 1.25;
    spec.walls.repulsion_energy = 10.0;
    spec.fluid.body_force = [g, 0.0, 0.0];
    for lat in spec.lattices.iter_mut().filter(|l| l.wall.is_none()) {
        lat.velocity = InitialVelocity::Thermal;
    }
    let nu = spec.fluid.shear_viscosity / 0.8;
    let u_max = g / (2.0 * nu) * (l / 2.0).powi(2);
    let mut sim = Simulation::new(spec).unwrap();
    for _ in 0..6000 {
        sim.step().unwrap();
    }
    let mut series: Vec<Vec<f64>> = vec![Vec::new(); 8];
    for k in 0..12000 {
        sim.step().unwrap();
        if k % 20 != 0 {
            continue;
        }
        let ps = sim.particles();
        let mut bins = [(0.0f64, 0.0f64); 8];
        for i in ps.fluid_indices() {
            let z = ps.pos[i][2];
            let want = g / (2.0 * nu) * (z - WALL) * (WALL + l - z);
            let b = (((z - WALL) / 5.0).floor().max(0.0) as usize).min(7);
            bins[b].0 += ps.vel[i][0] - want;
            bins[b].1 += 1.0;
        }
        for (s, b) in series.iter_mut().zip(bins) {
            s.push(b.0 / b.1.max(1.0));
        }
    }
    assert_eq!(sim.counters().wall_crossings, 0);
    for (b, s) in series.iter().enumerate() {
        let mean = s.iter().sum::<f64>() / s.len() as f64;
        let (err, _) = mesomix_engine::stats::correlated_stderr(s);
        eprintln!(
            "Poiseuille slab {b}: (u − u_exact)/u_max = {:+.2} % ± {:.2} %",
            100.0 * mean / u_max,
            100.0 * err / u_max
        );
        assert!(
            mean.abs() / u_max < tol + 3.0 * err / u_max,
            "Poiseuille slab {b}: {mean} ± {err}"
        );
    }
}

#[test]
#[ignore = "measurement: Morris's β_max = 1.5 on the velocity (run with --ignored --nocapture)"]
fn morris_beta_max_for_velocity() {
    couette(1.5, 1.0);
    poiseuille(1.5, 1.0);
}

#[test]
fn walls_keep_the_trajectory_independent_of_thread_count() {
    let run = |threads: usize| {
        let mut spec = channel(15.0, 40.0, 0.4, 0.6, 0.05, Motion::Moving);
        spec.fluid.temperature = 1.0;
        spec.run.dt = 0.02;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = Simulation::new(spec).unwrap();
            for _ in 0..200 {
                sim.step().unwrap();
            }
            (
                trajectory_hash(sim.particles()),
                sim.solute_through_walls().to_bits(),
            )
        })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}
