//! The short `validate structure-factor` (issue #21).
//!
//! Fixed particles: the m = 25 lattice, `paper` and `generic` schemes, a tenth of the full
//! length. Each judged wave-vector class (at least 50 relaxation times in the run) must have S(k)
//! at the scheme's one-particle variance and Γ(k) at the discrete SPH operator's eigenvalue,
//! within the errors from the run's own series × Student's t quantile of a 5 % family-wise rate
//! over all checks (module docs); and the continuum (D/ρ) k², which the lattice operator is not, must be
//! rejected at the largest k by the same tolerance — so the check can tell the two apart.
//! Moving particles: see the second test.

use mesomix_validate::structure_factor::run;

#[test]
fn the_short_structure_factor_validation_passes_and_tells_lattice_from_continuum() {
    let dir = tempfile::tempdir().unwrap();
    let report = run(true, &[25.0], 0, 2, dir.path(), &mut |_| {}).unwrap();
    assert_eq!(report.rows.len(), 20);
    let judged: Vec<_> = report.rows.iter().filter(|r| r.judged).collect();
    assert!(judged.len() >= 8, "{}", report.table_markdown);
    assert!(report.all_pass, "{}", report.table_markdown);
    for r in report.rows.iter().filter(|r| r.judged && r.n == [3, 3, 0]) {
        let [lo, hi] = r.gamma_bounds.unwrap();
        assert!(
            !(lo..=hi).contains(&r.gamma_continuum),
            "{}",
            report.table_markdown
        );
    }
    for f in [
        "structure_factor.md",
        "structure_factor.json",
        "structure_factor.png",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
}

/// The short moving-particle part (two runs of 400 time units of the p_b = 0 fluid): every
/// class's transverse and longitudinal currents hold k_BT per mode (equipartition, against the
/// run's one-particle ⟨m v_α²⟩), and every transverse mode starts to decay at the rate of the
/// SDPD viscous operator on the sampled configurations (to second order in the 0.5 lag), within
/// the errors of each series' own sampling × the normal quantile of a 5 % family-wise rate
/// (module docs of `current_modes`). The continuum η k²/ρ, which the operator is not at
/// kh = 1.8, must be rejected by the same tolerance at (2,1,1), so the check can tell them apart.
#[test]
fn the_short_moving_structure_factor_holds_equipartition_and_the_viscous_operator() {
    let dir = tempfile::tempdir().unwrap();
    let report = mesomix_validate::current_modes::run(true, 0, 2, dir.path(), &mut |_| {}).unwrap();
    assert_eq!(report.rows.len(), 12);
    assert!(report.all_pass, "{}", report.table_markdown);
    assert_eq!(
        report.rows.iter().filter(|r| r.initial_rate_judged).count(),
        6
    );
    for r in &report.rows {
        // The bars are those of the modes: a few per cent, not a loose band.
        assert!(
            r.s_tolerance / r.s_reference < 0.25,
            "{}",
            report.table_markdown
        );
        if r.initial_rate_judged && r.n == [2, 1, 1] {
            assert!(
                (r.initial_rate - r.rate_continuum).abs() > r.initial_rate_tolerance,
                "{}",
                report.table_markdown
            );
        }
    }
    for f in [
        "structure_factor_moving.md",
        "structure_factor_moving.json",
        "structure_factor_moving.png",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
}
