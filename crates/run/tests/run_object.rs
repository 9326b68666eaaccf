//! The stateful [`Run`]: advancing it in several calls gives the trajectory, the observed states
//! and the outcome of one `run_session` over the whole plan; it refuses to go past the plan's
//! end and to finish before it.

use mesomix_config::{RunConfig, load_file, parse_overrides};
use mesomix_run::profile::ProfileSpec;
use mesomix_run::runner::{Phase, Run, RunError, RunOptions, RunOutcome, run_session};
use std::path::PathBuf;

/// `examples/<name>.toml` with the overrides and one profile along z.
fn example(name: &str, set: &[&str]) -> RunConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(format!("{name}.toml"));
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let overrides = parse_overrides(&set).unwrap();
    let mut cfg = load_file(&path, &overrides).unwrap_or_else(|e| panic!("{}", e.render(name, "")));
    cfg.output.profiles = vec![ProfileSpec {
        axis: 2,
        bins: 5,
        window: None,
    }];
    cfg
}

/// Everything a run reports, as text that compares f64 bits exactly (NaN equal to itself).
fn fingerprint(o: &RunOutcome) -> String {
    format!(
        "{:016x} {:?} {} {:?} {:?} {:?} {:?} {:?} {:?}",
        o.trajectory_hash,
        o.counters,
        o.samples,
        o.groups,
        o.thermo,
        o.averages,
        o.profiles,
        o.events_fired,
        o.solute_through_walls.to_bits()
    )
}

#[test]
fn advancing_in_pieces_equals_one_session() {
    // Walls with the Dirichlet switch at t = 2 (step 40): chunks that end inside equilibration,
    // right at its end, right before the event and at the end of the run.
    let cfg = example(
        "diffusion_walls",
        &[
            "event.0.at_time=2.0",
            "run.dt=0.05",
            "run.equilibration_steps=20",
            "run.steps=80",
            "run.sample_every=2",
        ],
    );
    let mut seen_once = Vec::new();
    let once = run_session(
        &cfg,
        |_| {},
        RunOptions::default(),
        &mut |_| {},
        &mut |sim, step, phase| {
            seen_once.push((step, phase, sim.time().to_bits()));
            Ok(())
        },
    )
    .unwrap();
    let mut run = Run::new(&cfg, |_| {}, RunOptions::default()).unwrap();
    assert_eq!(
        (run.steps_done(), run.total_steps(), run.remaining()),
        (0, 100, 100)
    );
    assert_eq!(run.phase(), Phase::Equilibration);
    let mut seen = Vec::new();
    let mut finals = 0;
    for n in [0, 7, 13, 20, 0, 1, 59] {
        run.advance(
            n,
            &mut |p| finals += usize::from(p.done == p.total),
            &mut |sim, step, phase| {
                seen.push((step, phase, sim.time().to_bits()));
                Ok(())
            },
        )
        .unwrap();
    }
    assert_eq!(run.steps_done(), 100);
    assert_eq!(run.remaining(), 0);
    assert_eq!(run.phase(), Phase::Production);
    assert_eq!(run.time().to_bits(), (100.0 * 0.05f64).to_bits());
    assert_eq!(finals, 1, "one closing progress report");
    assert_eq!(seen, seen_once, "the observer sees the same states");
    assert_eq!(seen.first().map(|s| s.0), Some(0));
    assert_eq!(seen.len(), 101);
    let pieces = run.finish().unwrap();
    assert_eq!(pieces.events_fired, [(0, 40)]);
    assert_eq!(fingerprint(&pieces), fingerprint(&once));
}

#[test]
fn advancing_past_the_plan_or_finishing_early_is_refused() {
    let cfg = example(
        "fixed_lattice",
        &["run.equilibration_steps=5", "run.steps=10"],
    );
    let mut run = Run::new(&cfg, |_| {}, RunOptions::default()).unwrap();
    let mut observe = |_: &_, _, _| Ok(());
    run.advance(12, &mut |_| {}, &mut observe).unwrap();
    let err = run.advance(4, &mut |_| {}, &mut observe).unwrap_err();
    assert!(
        matches!(
            err,
            RunError::Beyond {
                step: 12,
                steps: 4,
                total: 15
            }
        ),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains("ends at step 15") && text.contains("raise run.steps"),
        "{text}"
    );
    assert_eq!(run.steps_done(), 12, "a refused advance takes no step");
    let err = run
        .advance(u64::MAX, &mut |_| {}, &mut observe)
        .unwrap_err();
    assert!(matches!(err, RunError::Beyond { .. }), "{err:?}");
    let err = Run::new(&cfg, |_| {}, RunOptions::default())
        .unwrap()
        .finish()
        .unwrap_err();
    assert!(
        matches!(err, RunError::Unfinished { step: 0, total: 15 }),
        "{err:?}"
    );
    assert!(err.to_string().contains("remaining 15 steps"), "{err}");
    run.advance(3, &mut |_| {}, &mut observe).unwrap();
    assert_eq!(run.finish().unwrap().counters.steps, 15);
}
