//! Statistical validation on fixed lattices (paper Sec. IV case 1), short versions of
//! `mesomix validate fig1`. Every tolerance is derived from the run's own sampling error
//! (σ from the integrated autocorrelation time of the per-sample moments) plus, where stated, the Euler–Maruyama bias kΔt/2 (k ≈ 0.5 for
//! m = 25, ≈ 0.2 for m = 100/200, measured) and the model allowance of MODEL §4.4.
//! 3σ bounds: a correct code fails one of these by chance with probability < 0.3 % per test
//! (and, the seeds being fixed, the outcome is reproducible).

use mesomix_config::{RunConfig, load_str};
use mesomix_run::runner::{RunOutcome, run};

fn config(text: &str) -> RunConfig {
    load_str(text, &[]).unwrap_or_else(|e| panic!("{}", e.render("test", text)))
}

fn single_thread(cfg: &RunConfig) -> RunOutcome {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| run(cfg, 1, &mut |_| {})).unwrap()
}

/// The m = 25 lattice of the paper (8³ in a periodic 25³ box, h = 3.75).
fn m25(scheme: &str, entropy: &str, phi: f64, dt: f64, steps: u64, seed: u64) -> String {
    format!(
        r#"version = 1
[box]
lengths = [25.0, 25.0, 25.0]
[concentration]
scheme = "{scheme}"
entropy = "{entropy}"
[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [25.0, 25.0, 25.0]
cells = [8, 8, 8]
mass = 25.0
phi = {phi}
smoothing_length = 3.75
[run]
dt = {dt}
equilibration_steps = {eq}
steps = {steps}
sample_every = 5
seed = {seed}
"#,
        eq = (40.0 / dt) as u64
    )
}

/// Deviation of the measured variance from Eq. (31) × finite-system factor, its σ, and the
/// exact-law prediction (infinite system) — as in `validate fig1`.
fn deviation(o: &RunOutcome) -> (f64, f64, f64) {
    let (g, p, e31) = (&o.groups[0], &o.predictions[0], o.eq31[0]);
    let reference = e31 * p.variance_finite / p.moments.variance;
    eprintln!(
        "deviation {:+.4} ± {:.4}, exact law {:+.4}",
        g.phi_variance / reference - 1.0,
        g.phi_variance_stderr / reference,
        p.moments.variance / e31 - 1.0
    );
    (
        g.phi_variance / reference - 1.0,
        g.phi_variance_stderr / reference,
        p.moments.variance / e31 - 1.0,
    )
}

const EM_BIAS_M25_DT005: f64 = 0.5 * 0.005 / 2.0;

#[test]
fn generic_binomial_variance_matches_the_exact_law() {
    // Predicted −0.19 % (MODEL §4.4 binomial column); σ ≈ 0.8 % for 120 time units.
    let o = single_thread(&config(&m25(
        "generic", "binomial", 0.25, 0.005, 24_000, 11,
    )));
    let (dev, sigma, exact) = deviation(&o);
    assert!((exact + 0.0019).abs() < 0.0005, "exact law {exact}");
    let tol = 3.0 * sigma + EM_BIAS_M25_DT005;
    assert!(sigma < 0.012, "σ = {sigma}: run too short to test anything");
    assert!(
        (dev - exact).abs() < tol,
        "deviation {dev:+.4} vs exact {exact:+.4}, tolerance {tol:.4}"
    );
    assert!(
        (o.groups[0].phi_mean - 0.25).abs() < 1e-12,
        "mean is fixed by conservation"
    );
}

#[test]
fn generic_stirling_variance_is_reduced_as_its_exact_law_predicts() {
    // exp(S_stirling) predicts −4.06 % at m = 25, φ̄ = 0.5 (MODEL §4.4) — clearly not Eq. (31).
    let o = single_thread(&config(&m25("generic", "stirling", 0.5, 0.005, 24_000, 12)));
    let (dev, sigma, exact) = deviation(&o);
    assert!((exact + 0.0406).abs() < 0.0005, "exact law {exact}");
    let tol = 3.0 * sigma + EM_BIAS_M25_DT005;
    assert!(tol < 0.03, "tolerance {tol} would not separate −4 % from 0");
    assert!(
        (dev - exact).abs() < tol,
        "deviation {dev:+.4} vs exact {exact:+.4}, tolerance {tol:.4}"
    );
}

#[test]
fn paper_scheme_reproduces_the_papers_reported_deviation() {
    // The paper reports −6.5 % at m = 25, φ̄ = 0.25; MODEL §4.4 allows 1 % for its
    // linearisation error beyond the sampling error.
    let o = single_thread(&config(&m25("paper", "stirling", 0.25, 0.005, 24_000, 13)));
    let (dev, sigma, _) = deviation(&o);
    let tol = 3.0 * sigma + 0.01 + EM_BIAS_M25_DT005;
    assert!(
        (dev + 0.065).abs() < tol,
        "deviation {dev:+.4} vs paper −0.065, tolerance {tol:.4}"
    );
}

#[test]
fn two_mass_checkerboard_has_equal_means_and_eq31_variances_with_binomial_entropy() {
    // MODEL §4.4: with `generic`/`binomial` particles of m = 100 and 200 at the same chemical
    // potential have the same mean φ (Stirling would split them by 1.3e-3) and each the
    // variance of Eq. (31).
    let text = r#"version = 1
[box]
lengths = [50.0, 50.0, 50.0]
[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [50.0, 50.0, 50.0]
cells = [10, 10, 10]
mass = 100.0
alternate_mass = 200.0
phi = 0.25
smoothing_length = 6.0
[run]
dt = 0.01
equilibration_steps = 8000
steps = 20000
sample_every = 5
seed = 21
"#;
    let o = single_thread(&config(text));
    assert_eq!(o.groups.len(), 2);
    let (a, b) = (&o.groups[0], &o.groups[1]);
    eprintln!(
        "means {:.5} ± {:.5} (m={}), {:.5} ± {:.5} (m={})",
        a.phi_mean, a.phi_mean_stderr, a.mass, b.phi_mean, b.phi_mean_stderr, b.mass
    );
    let se = (a.phi_mean_stderr.powi(2) + b.phi_mean_stderr.powi(2)).sqrt();
    assert!(
        (a.phi_mean - b.phi_mean).abs() < 3.0 * se,
        "means {} and {} differ by more than 3σ = {}",
        a.phi_mean,
        b.phi_mean,
        3.0 * se
    );
    let em_bias = 0.2 * 0.01 / 2.0;
    for ((g, p), e31) in o.groups.iter().zip(&o.predictions).zip(&o.eq31) {
        let reference = e31 * p.variance_finite / p.moments.variance;
        let dev = g.phi_variance / reference - 1.0;
        let tol = 3.0 * g.phi_variance_stderr / reference + em_bias;
        eprintln!("m = {}: deviation {dev:+.4}, tolerance {tol:.4}", g.mass);
        assert!(
            dev.abs() < tol,
            "m = {}: variance deviates {dev:+.4} from Eq. (31), tolerance {tol:.4}",
            g.mass
        );
    }
}

#[test]
fn solute_is_conserved_and_bounded_through_bridge_refinements() {
    // Δt = 0.02 at m = 25, φ̄ = 0.25 makes plain Euler–Maruyama leave [0, 1] often; the
    // Brownian-bridge sub-steps must keep every φ inside and Σ m φ to round-off.
    let o = single_thread(&config(&m25("generic", "binomial", 0.25, 0.02, 3000, 5)));
    assert!(o.counters.bridge_refinements > 0, "no refinement exercised");
    let ps = o.sim.particles();
    assert!(ps.phi.iter().all(|&p| (0.0..=1.0).contains(&p)));
    let rel = (ps.solute() - o.solute_initial).abs() / o.solute_initial;
    assert!(rel < 1e-12, "solute drift {rel:e}");
}

#[test]
fn stop_policy_reports_the_step_and_particle() {
    let mut cfg = config(&m25("generic", "binomial", 0.25, 0.02, 3000, 5));
    if let Some(s) = cfg.sim.solute.as_mut() {
        s.bounds = mesomix_engine::spec::BoundsPolicy::Stop;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let err = pool.install(|| run(&cfg, 1, &mut |_| {})).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("step ") && msg.contains("particle ") && msg.contains("outside [0, 1]"),
        "{msg}"
    );
}

#[test]
fn trajectory_is_bit_identical_for_one_two_and_three_threads() {
    // φ̄ = 0.1 at m = 25 (2.5 solute molecules per particle) at Δt = 0.02 exercises deep
    // Brownian-bridge refinements, the rare path, in every run; 14 336 pairs give several chunks.
    let cfg = config(&m25("generic", "binomial", 0.1, 0.02, 400, 9));
    let hash = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let o = pool.install(|| run(&cfg, 1, &mut |_| {})).unwrap();
        assert!(o.counters.bridge_refinements > 0);
        o.trajectory_hash
    };
    let h1 = hash(1);
    assert_eq!(h1, hash(2));
    assert_eq!(h1, hash(3));
}
