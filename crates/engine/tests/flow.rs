//! Moving particles (paper Sec. IV case 2): momentum conservation, equipartition, determinism.
//! Tolerances are derived from the sampling error of each measured quantity.

use mesomix_engine::geometry::SimBox;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::*;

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
        },
        solute: solute.then_some(SoluteParams {
            scheme: Scheme::Generic,
            entropy: Entropy::Binomial,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Stop,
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
        }],
        run: RunParams {
            motion: Motion::Moving,
            dt,
            equilibration_steps: 0,
            steps: 0,
            sample_every: 1,
            seed,
            integrator: Integrator::default(),
        },
        neighbour: NeighbourParams::default(),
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
    let mut sim = Simulation::new(case2(0.01, true, 3)).unwrap();
    let p_scale: f64 = {
        let ps = sim.particles();
        ps.fluid_indices()
            .map(|i| ps.mass[i] * ps.vel[i][0].abs())
            .sum()
    };
    let solute0 = sim.particles().solute();
    for _ in 0..500 {
        sim.step().unwrap();
    }
    let mut t_sum = [0.0; 3];
    let mut samples = Vec::new();
    for s in 0..3000 {
        sim.step().unwrap();
        if s % 10 == 0 {
            let t = kinetic_temperature(&sim);
            for k in 0..3 {
                t_sum[k] += t[k];
            }
            samples.push((t[0] + t[1] + t[2]) / 3.0);
        }
    }
    let n = samples.len() as f64;
    let t_mean = samples.iter().sum::<f64>() / n;
    eprintln!(
        "T_kin = {t_mean:.4} (x {:.4}, y {:.4}, z {:.4}), list builds {}",
        t_sum[0] / n,
        t_sum[1] / n,
        t_sum[2] / n,
        sim.counters().list_builds
    );
    let p = sim.particles().momentum();
    for k in 0..3 {
        assert!(
            p[k].abs() <= 1e-10 * p_scale,
            "momentum {p:?} vs scale {p_scale}"
        );
    }
    let ds = (sim.particles().solute() - solute0).abs() / solute0;
    assert!(ds < 1e-12, "solute drift {ds:e}");
    // One sample of T over 999 dof per component has relative σ √(2/2997) = 2.6 %; successive
    // samples (0.1 apart) are correlated over the velocity relaxation time (~1 time unit here),
    // so the mean of 300 samples over 30 time units has σ ≲ 2.6 %/√15 ≈ 0.7 %. Integrator error
    // at Δt = 0.01 is expected well below that (issue #3 asks for 0.5 % at the recommended Δt).
    assert!((t_mean - 1.0).abs() < 0.03, "T_kin = {t_mean}");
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
#[ignore]
fn explore_temperature_vs_dt() {
    for dt in [0.02, 0.01] {
        let mut sim = Simulation::new(case2(dt, false, 3)).unwrap();
        let steps = (160.0 / dt) as usize;
        let mut line = String::new();
        let (mut acc, mut n) = (0.0, 0.0);
        for s in 0..steps {
            sim.step().unwrap();
            let t = kinetic_temperature(&sim);
            let t = (t[0] + t[1] + t[2]) / 3.0;
            if s > steps / 2 {
                acc += t;
                n += 1.0;
            }
            if s % (steps / 16) == 0 {
                line += &format!(" {t:.3}");
            }
        }
        eprintln!(
            "dt {dt}: T(t) ={line}; mean over second half {:.4}",
            acc / n
        );
    }
}
