//! Quick look at one Fig. 1 case: `cargo run --release --example quick_fig1 -- M PHI SCHEME ENTROPY DT STEPS`.
use mesomix_engine::geometry::SimBox;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::*;
use mesomix_engine::stats::PhiStats;
use mesomix_engine::theory::{GroupSize, eq31_variance, stationary_groups};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m: f64 = a[1].parse().unwrap();
    let phi: f64 = a[2].parse().unwrap();
    let scheme = if a[3] == "paper" {
        Scheme::Paper
    } else {
        Scheme::Generic
    };
    let entropy = if a[4] == "stirling" {
        Entropy::Stirling
    } else {
        Entropy::Binomial
    };
    let dt: f64 = a[5].parse().unwrap();
    let steps: u64 = a[6].parse().unwrap();
    let (l, n, h) = match m as u32 {
        25 => (25.0, 8, 3.75),
        100 => (50.0, 10, 6.0),
        _ => (50.0, 8, 7.5),
    };
    let spec = SimSpec {
        sim_box: SimBox::new([l; 3], [true; 3]),
        kernel: KernelKind::CubicSpline,
        fluid: FluidParams {
            temperature: 1.0,
            molecule_mass: 1.0,
            diffusivity: 1.0,
        },
        solute: Some(SoluteParams {
            scheme,
            entropy,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Substep { max_depth: 12 },
        }),
        lattices: vec![LatticeSpec {
            lo: [0.0; 3],
            hi: [l; 3],
            cells: [n; 3],
            mass: m,
            phi,
            smoothing_length: h,
            alternate_mass: None,
        }],
        run: RunParams {
            motion: Motion::Fixed,
            dt,
            equilibration_steps: 0,
            steps,
            sample_every: 10,
            seed: 7,
        },
    };
    let mut sim = Simulation::new(spec).unwrap();
    let eq = (2.0 / dt) as u64 * 20;
    for _ in 0..eq {
        sim.step().unwrap();
    }
    let mut st = PhiStats::new(sim.particles(), steps / 10, 50, |_| (0.0, 1.0));
    let t0 = std::time::Instant::now();
    for s in 0..steps {
        sim.step().unwrap();
        if s % 10 == 0 {
            st.sample(sim.particles());
        }
    }
    let el = t0.elapsed().as_secs_f64();
    let r = &st.results()[0];
    let np = sim.particles().len();
    let th = stationary_groups(
        entropy,
        1.0,
        &[GroupSize { mass: m, count: np }],
        sim.particles().solute(),
    );
    let e31 = eq31_variance(phi, m, 1.0);
    println!(
        "pairs/particle {:.1}  pair-updates/s {:.3e}",
        2.0 * sim.pairs().len() as f64 / np as f64,
        sim.pairs().len() as f64 * steps as f64 / el
    );
    println!(
        "mean {:.5}  var dev {:+.3}% ± {:.3}%  exact(finite) {:+.3}%  exact(inf) {:+.3}%  oob {} refinements {}",
        r.phi_mean,
        100.0 * (r.phi_variance / e31 - 1.0),
        100.0 * r.phi_variance_stderr / e31,
        100.0 * (th[0].variance_finite / e31 - 1.0),
        100.0 * (th[0].moments.variance / e31 - 1.0),
        sim.counters().phi_out_of_bounds,
        sim.counters().bridge_refinements
    );
}
