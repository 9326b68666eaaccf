//! Moving particles (paper Sec. IV case 2): momentum conservation, equipartition, determinism.
//! Tolerances are derived from the sampling error of each measured quantity.

use mesomix_engine::geometry::SimBox;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::*;
use mesomix_engine::stats::correlated_stderr;

/// The paper's case 2 at m = 100: 10³ particles in a periodic 50³ box, h = 6, ρ = 0.8,
/// η = 1.967, ζ = 0.966, linear EOS c = 5 (p = c²ρ), thermal start.
fn case2(dt: f64, solute: bool, seed: u64) -> SimSpec {
    SimSpec {
        sim_box: SimBox::new([50.0; 3], [true; 3]),
        kernel: KernelKind::CubicSpline,
        fluid: FluidParams {
            temperature: 1.0,
            molecule_mass: 1.0,
            diffusivity: 1.0,
            shear_viscosity: 1.967,
            bulk_viscosity: 0.966,
            eos: Eos::default(),
            body_force: [0.0; 3],
        },
        solute: solute.then_some(SoluteParams {
            scheme: Scheme::Generic,
            entropy: Entropy::Binomial,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Stop,
            antithetic: false,
        }),
        lattices: vec![LatticeSpec {
            lo: [0.0; 3],
            hi: [50.0; 3],
            cells: [10; 3],
            mass: 100.0,
            phi: 0.5,
            velocity: InitialVelocity::Thermal,
            smoothing_length: 6.0,
            alternate_mass: None,
            arrangement: Default::default(),
            wall: None,
        }],
        run: RunParams {
            motion: Motion::Moving,
            dt,
            seed,
            integrator: Integrator::default(),
            solute_integrator: SoluteIntegrator::default(),
        },
        neighbour: NeighbourParams::default(),
        walls: Default::default(),
        smoothing: Default::default(),
        interfaces: Vec::new(),
    }
}

/// Σ m v_k² / (N − 1) per component (total momentum is zero).
fn kinetic_temperature(sim: &Simulation) -> [f64; 3] {
    let ps = sim.particles();
    let n = ps.len() as f64;
    std::array::from_fn(|k| {
        ps.fluid_indices()
            .map(|i| ps.mass[i] * ps.vel[i][k].powi(2))
            .sum::<f64>()
            / (n - 1.0)
    })
}

#[test]
fn momentum_is_conserved_and_temperature_is_equipartitioned() {
    // Δt = 0.01; the lattice start releases heat (the simple-cubic lattice is not the SPH
    // ground state under p = c²ρ): T_kin peaks at 1.4 and is back near 1 after ~50 time units,
    // but a slow structural relaxation keeps it +0.9 % high for a few hundred more (measured:
    // 1.009 averaged over 60–260, 1.0005 over 300–400). This test samples 60–120.
    let dt = 0.01;
    let mut sim = Simulation::new(case2(dt, true, 3)).unwrap();
    let p_scale: f64 = {
        let ps = sim.particles();
        ps.fluid_indices()
            .map(|i| ps.mass[i] * ps.vel[i][0].abs())
            .sum()
    };
    let solute0 = sim.particles().solute();
    for _ in 0..6000 {
        sim.step().unwrap();
    }
    let mut series: [Vec<f64>; 3] = Default::default();
    for _ in 0..6000 {
        sim.step().unwrap();
        let t = kinetic_temperature(&sim);
        for k in 0..3 {
            series[k].push(t[k]);
        }
    }
    let p = sim.particles().momentum();
    for k in 0..3 {
        assert!(
            p[k].abs() <= 1e-10 * p_scale,
            "momentum {p:?} vs scale {p_scale}"
        );
    }
    let ds = (sim.particles().solute() - solute0).abs() / solute0;
    assert!(ds < 1e-12, "solute drift {ds:e}");
    // Each component's mean with its correlated standard error; tolerance 3σ plus that
    // relaxation offset (1 %). `mesomix validate flow-equilibrium` checks the equilibrated value.
    for (k, s) in series.iter().enumerate() {
        let mean = s.iter().sum::<f64>() / s.len() as f64;
        let (err, tau) = correlated_stderr(s);
        eprintln!("T_{k} = {mean:.4} ± {err:.4} (τ = {tau:.0} steps)");
        let tol = 3.0 * err + 0.01;
        assert!((mean - 1.0).abs() < tol, "T_{k} = {mean} ± {err}");
    }
}

#[test]
fn phi_variance_with_flow_matches_the_exact_law() {
    // Paper's case 2 at m = 25 (8³ in 25³, h = 3.75), φ̄ = 0.5, generic/binomial, φ advanced by
    // the split Euler–Maruyama step at the moving positions. The stationary law does not depend
    // on the motion: variance per Eq. (31) × finite-system factor (1 − 1/512).
    let mut spec = case2(0.005, true, 8);
    spec.sim_box = SimBox::new([25.0; 3], [true; 3]);
    spec.lattices[0].hi = [25.0; 3];
    spec.lattices[0].cells = [8; 3];
    spec.lattices[0].mass = 25.0;
    spec.lattices[0].smoothing_length = 3.75;
    let mut sim = Simulation::new(spec).unwrap();
    for _ in 0..8000 {
        sim.step().unwrap();
    }
    let mut u = Vec::new();
    for s in 0..20_000 {
        sim.step().unwrap();
        if s % 5 == 0 {
            let ps = sim.particles();
            let n = ps.len() as f64;
            u.push(ps.phi.iter().map(|p| (p - 0.5).powi(2)).sum::<f64>() / n);
        }
    }
    let var = u.iter().sum::<f64>() / u.len() as f64;
    let (err, _) = correlated_stderr(&u);
    let expect = 0.25 / 25.0 * (1.0 - 1.0 / 512.0);
    let dev = var / expect - 1.0;
    eprintln!(
        "moving φ variance deviation {dev:+.4} ± {:.4}",
        err / expect
    );
    // 3σ plus the Euler–Maruyama bias kΔt/2 ≈ 0.5 × 0.005 / 2.
    assert!(dev.abs() < 3.0 * err / expect + 0.00125, "deviation {dev}");
}

#[test]
fn moving_trajectory_is_bit_identical_for_one_two_and_three_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = Simulation::new(case2(0.01, true, 5)).unwrap();
            for _ in 0..300 {
                sim.step().unwrap();
            }
            assert!(sim.counters().list_builds > 1, "no rebuild exercised");
            trajectory_hash(sim.particles())
        })
    };
    let h1 = run(1);
    assert_eq!(h1, run(2));
    assert_eq!(h1, run(3));
}

#[test]
fn verlet_list_never_misses_a_pair_inside_the_support() {
    // After every step of a moving run, every pair closer than its kernel support (brute force
    // over all images) must be in the list, however many steps since the last rebuild.
    let mut spec = case2(0.02, false, 4);
    spec.sim_box = SimBox::new([30.0; 3], [true; 3]);
    spec.lattices[0].hi = [30.0; 3];
    spec.lattices[0].cells = [6; 3];
    let mut sim = Simulation::new(spec).unwrap();
    let kernel = KernelKind::CubicSpline;
    for _ in 0..400 {
        sim.step().unwrap();
        let ps = sim.particles();
        let cut: Vec<f64> = ps.h.iter().map(|&h| kernel.support(h)).collect();
        let needed =
            mesomix_engine::neighbour::brute_force_pairs(&ps.pos, &cut, &sim.spec().sim_box);
        let list = sim.pairs();
        let mut have: Vec<(u32, u32, [i8; 3])> = (0..list.len())
            .map(|p| (list.i[p], list.j[p], list.image[p]))
            .collect();
        have.sort_unstable();
        for pair in needed {
            assert!(
                have.binary_search(&pair).is_ok(),
                "pair {pair:?} missing at step {}",
                sim.counters().steps
            );
        }
    }
    assert!(
        sim.counters().list_builds > 3,
        "too few rebuilds: {}",
        sim.counters().list_builds
    );
}

/// An event's body force is a run-time control (the spec keeps its value) and acts as Newton's
/// second law says: the pair forces are antisymmetric and cancel, so the total momentum changes by
/// M g per unit time — over n steps by M g (n − ½) Δt, because the first step's half kick uses the
/// accelerations evaluated before the event (velocity Verlet, MODEL §7: the force is switched on
/// half a step late). To round-off: 1e-9 relative to M|g| n Δt.
#[test]
fn a_body_force_event_changes_the_controls_not_the_spec_and_pushes_the_fluid() {
    let spec = case2(0.01, false, 11);
    let mut sim = Simulation::new(spec.clone()).unwrap();
    let g = [0.02, -0.01, 0.005];
    sim.apply(&Action::BodyForce(g));
    assert_eq!(sim.spec(), &spec, "an event must not change the spec");
    assert_eq!(sim.controls().body_force, g);
    let p0 = sim.particles().momentum();
    let m = sim.particles().fluid_mass();
    let n = 20;
    for _ in 0..n {
        sim.step().unwrap();
    }
    let p1 = sim.particles().momentum();
    let t = n as f64 * spec.run.dt;
    for k in 0..3 {
        let want = m * g[k] * (t - 0.5 * spec.run.dt);
        let got = p1[k] - p0[k];
        let scale = m * g.iter().map(|x| x.abs()).fold(0.0, f64::max) * t;
        assert!(
            (got - want).abs() < 1e-9 * scale,
            "axis {k}: Δp = {got}, M g t = {want}"
        );
    }
}
