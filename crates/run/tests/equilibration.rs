//! The equilibration check of issue #21 on the case a new user meets first: the reference fluid
//! (examples/flow_case2, solute off) with the paper's background pressure p_b = c²ρ₀ = 20.
//!
//! From a simple-cubic lattice the particles rearrange for ~100 time units and release heat
//! (docs/equilibration.md: T_kin 1.25 over the first 20 time units, ~1.04 over the next 40, and
//! ⟨ρ⟩ still falling); with the 20 time units of equilibration a user might guess, production
//! drifts and the run must say so. A body-centred cubic start at the same number density is
//! stable at this pressure: after the same 20 time units nothing drifts and T_kin is the fluid's
//! temperature within its error bar.

use mesomix_config::{RunConfig, load_file, parse_overrides};
use mesomix_run::runner::{RunOptions, run_session};
use mesomix_run::summary::Summary;
use std::path::PathBuf;

/// examples/flow_case2.toml, solute off, with the overrides.
fn case(set: &[&str]) -> RunConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/flow_case2.toml");
    let mut all = vec!["concentration.scheme=off".to_owned()];
    all.extend(set.iter().map(|s| s.to_string()));
    load_file(&path, &parse_overrides(&all).unwrap())
        .unwrap_or_else(|e| panic!("{}", e.render("", "")))
}

fn summary(cfg: &RunConfig) -> Summary {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let out = pool
        .install(|| {
            run_session(
                cfg,
                |_| {},
                RunOptions::default(),
                &mut |_| {},
                &mut |_, _, _| Ok(()),
            )
        })
        .unwrap();
    Summary::new(&out, 2)
}

/// 20 time units of equilibration, 40 of production (400 samples).
const SCHEDULE: [&str; 2] = ["run.equilibration_steps=2000", "run.steps=4000"];

#[test]
fn a_melting_simple_cubic_start_is_flagged_and_a_bcc_start_is_not() {
    // 6³ simple-cubic sites in a 30³ box (spacing 5, n = 0.008).
    let mut sc = vec![
        "box.lengths=[30.0,30.0,30.0]",
        "lattice.0.hi=[30.0,30.0,30.0]",
        "lattice.0.cells=[6,6,6]",
    ];
    sc.extend(SCHEDULE);
    let s = summary(&case(&sc));
    let check = s
        .equilibration_check
        .as_ref()
        .expect("400 samples are enough to judge");
    assert!(!check.stationary, "{check:?}");
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    let w = &s.warnings[0];
    assert!(
        w.starts_with("not equilibrated")
            && w.contains("run.equilibration_steps (now 2000 = 20 time units)"),
        "{w}"
    );
    assert!(w.contains("lattice.N.arrangement = \"bcc\""), "{w}");
    // The heat shows in T_kin: measured 1.04–1.07 over six seeds, each several σ above 1.
    let t_err = s.kinetic_temperature_stderr.unwrap();
    assert!(
        s.kinetic_temperature > 1.0 + 2.0 * t_err,
        "{} ± {t_err}",
        s.kinetic_temperature
    );

    // 4³ bcc cells of 2 sites in a box of 4 × 5 × 2^(1/3): the same n = 0.008.
    let l = 4.0 * 5.0 * 2f64.cbrt();
    let (bx, hi) = (
        format!("box.lengths=[{l},{l},{l}]"),
        format!("lattice.0.hi=[{l},{l},{l}]"),
    );
    let mut bcc = vec![
        bx.as_str(),
        hi.as_str(),
        "lattice.0.cells=[4,4,4]",
        "lattice.0.arrangement=\"bcc\"",
    ];
    bcc.extend(SCHEDULE);
    let s = summary(&case(&bcc));
    assert_eq!(s.particles, 128);
    let check = s.equilibration_check.as_ref().unwrap();
    // A stationary run exceeds the 3σ of a check in about 1 of 370 (for each of the three
    // correlated quantities); over 20 seeds of this case one run did, at 3.3σ.
    assert!(
        check.stationary && s.warnings.is_empty(),
        "{check:?} {:?}",
        s.warnings
    );
    // T_kin = T within 3σ of its own error bar (at this length the bars are ~1.4× too small,
    // docs/equilibration.md, so 3σ of them is ~2σ of the truth).
    let t_err = s.kinetic_temperature_stderr.unwrap();
    assert!(
        (s.kinetic_temperature - 1.0).abs() < 3.0 * t_err,
        "{} ± {t_err}",
        s.kinetic_temperature
    );
    // The production is 27 τ_int long: the summary says that its error bars may be too small.
    assert!(s.notes.iter().any(|n| n.contains("τ_int")), "{:?}", s.notes);
}

#[test]
fn a_bcc_lattice_is_refused_for_walls() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/couette.toml");
    let err = load_file(
        &path,
        &parse_overrides(&["lattice.0.arrangement=\"bcc\"".to_owned()]).unwrap(),
    )
    .unwrap_err()
    .render("couette.toml", "");
    assert!(
        err.contains("lattice.0.arrangement") && err.contains("not allowed on a wall"),
        "{err}"
    );
}
