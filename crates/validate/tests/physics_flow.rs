//! Flow validations in their quick form.

use mesomix_validate::flow::taylor_green;

#[test]
fn taylor_green_vortex_decays_at_the_viscous_rate() {
    // Deterministic (k_BT = 0): the decay rate must match the discrete SDPD operator on the
    // start lattice to 0.5 % (what is left is time-discretisation and the slow lattice
    // distortion) and the continuum 2ηk²/ρ to 2 % (12³ particles per wavelength, h = 1.2a:
    // lattice prediction +1.2 %).
    let dir = tempfile::tempdir().unwrap();
    let r = taylor_green(true, dir.path()).unwrap();
    eprintln!(
        "rate {:.5}: continuum {:.5} ({:+.2} %), lattice {:.5} ({:+.2} %)",
        r.rate,
        r.theory,
        100.0 * r.error,
        r.lattice_theory,
        100.0 * r.lattice_error
    );
    assert!(r.lattice_error.abs() < 0.005, "{}", r.table_markdown);
    assert!(r.error.abs() < 0.02, "{}", r.table_markdown);
    assert!(dir.path().join("taylor_green.png").is_file());
}
