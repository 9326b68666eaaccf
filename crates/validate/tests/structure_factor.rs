//! The short `validate structure-factor` (issue #21): the m = 25 lattice, `paper` and `generic`
//! schemes, a tenth of the full length. Each judged wave-vector class (at least 50 relaxation
//! times in the run) must have S(k) at the scheme's one-particle variance and Γ(k) at the
//! discrete SPH operator's eigenvalue, within the run's own block errors × the Student-t
//! quantile of a 5 % family-wise rate over all checks (module docs); and the continuum
//! (D/ρ) k², which the lattice operator is not, must be rejected at the largest k by the same
//! tolerance — so the check can tell the two apart.

use mesomix_validate::structure_factor::run;

#[test]
fn the_short_structure_factor_validation_passes_and_tells_lattice_from_continuum() {
    let dir = tempfile::tempdir().unwrap();
    let report = run(true, &[25.0], 2, dir.path(), &mut |_| {}).unwrap();
    assert_eq!(report.rows.len(), 20);
    let judged: Vec<_> = report.rows.iter().filter(|r| r.judged).collect();
    assert!(judged.len() >= 8, "{}", report.table_markdown);
    assert!(report.all_pass, "{}", report.table_markdown);
    for r in report.rows.iter().filter(|r| r.judged && r.n == [3, 3, 0]) {
        assert!(
            (r.gamma - r.gamma_continuum).abs() > r.gamma_tolerance,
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
