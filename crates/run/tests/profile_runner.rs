//! Profiles and events through the runner, on the small fixed-lattice example (512 particles).

use mesomix_config::{Event, EventTime};
use mesomix_config::{RunConfig, load_file, parse_overrides};
use mesomix_engine::spec::Action;
use mesomix_run::profile::{ProfileSpec, write_profiles};
use mesomix_run::runner::{RunOutcome, run};
use mesomix_run::summary::Summary;
use std::path::PathBuf;

/// examples/fixed_lattice.toml (8³ lattice in a periodic 25³ box, m = 25, φ = 0.25, Δt = 0.005,
/// sample_every = 10) with the given overrides.
fn example(set: &[&str]) -> RunConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/fixed_lattice.toml");
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let overrides = parse_overrides(&set).unwrap();
    load_file(&path, &overrides).unwrap_or_else(|e| panic!("{}", e.render("example", "")))
}

fn run_quiet(cfg: &RunConfig) -> RunOutcome {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| run(cfg, 1, &mut |_| {})).unwrap()
}

#[test]
fn windows_and_conservative_phi_profile_on_a_closed_periodic_lattice() {
    // 1100 production steps of Δt = 0.005 sampled every 10: 110 samples over t ∈ (0, 5.5];
    // windows of 1.0 → 5 complete windows of 20 samples and a partial one of 10.
    let mut cfg = example(&["run.steps=1100", "run.equilibration_steps=100"]);
    cfg.output.profiles.push(ProfileSpec {
        axis: 2,
        bins: 8,
        window: Some(1.0),
    });
    cfg.output.profiles.push(ProfileSpec {
        axis: 0,
        bins: 4,
        window: None,
    });
    let out = run_quiet(&cfg);
    assert_eq!(out.profiles.len(), 2);
    let (z, x) = (&out.profiles[0], &out.profiles[1]);
    assert_eq!((z.name.as_str(), x.name.as_str()), ("z", "x"));

    let spans: Vec<(usize, u64, bool)> = z
        .windows
        .iter()
        .map(|w| (w.index, w.samples, w.partial))
        .collect();
    assert_eq!(
        spans,
        [
            (0, 20, false),
            (1, 20, false),
            (2, 20, false),
            (3, 20, false),
            (4, 20, false),
            (5, 10, true)
        ]
    );
    let last = z.windows.last().unwrap();
    assert!((last.start - 5.0).abs() < 1e-12 && (last.end - 5.5).abs() < 1e-12);
    assert_eq!(x.windows.len(), 1);
    assert_eq!(x.windows[0].samples, 110);
    assert!((x.windows[0].end - 5.5).abs() < 1e-12);

    // Equal masses, 64 particles in every z bin (128 in every x bin): the mean of the bin φ is
    // the overall φ̄ in every window (Σ m φ is conserved), to round-off.
    for p in [z, x] {
        let per_bin = 512.0 / p.spec.bins as f64;
        for w in &p.windows {
            assert_eq!(w.bins.len(), p.spec.bins);
            for b in &w.bins {
                assert_eq!(b.count, per_bin);
                assert!(b.phi_stderr.is_finite() && b.phi_stderr > 0.0);
                assert_eq!(b.velocity, [0.0; 3]);
                assert_eq!(b.h, 3.75);
                assert!(b.density > 0.0);
            }
            let mean = w.bins.iter().map(|b| b.phi).sum::<f64>() / w.bins.len() as f64;
            assert!(
                (mean - out.phi_bar).abs() < 1e-12,
                "{mean} vs φ̄ = {}",
                out.phi_bar
            );
        }
    }
    // Bins really differ (fluctuations), so the check above is not trivial.
    let w0 = &z.windows[0];
    assert!(w0.bins.iter().any(|b| (b.phi - out.phi_bar).abs() > 1e-6));

    let dir = tempfile::tempdir().unwrap();
    let files = write_profiles(dir.path(), &out.profiles).unwrap();
    assert_eq!(files.len(), 6 + 2 + 1 + 2);
    let text = std::fs::read_to_string(dir.path().join("profiles/z_5.csv")).unwrap();
    assert!(
        text.starts_with(
            "# window 5: t = 5 .. 5.5 (production time, partial window), 10 samples, axis z, 8 bins\nx,count,density,phi,phi_stderr,vx,vy,vz,h\n"
        ),
        "{text}"
    );
    assert_eq!(text.lines().count(), 2 + 8);
    for f in ["x_0.csv", "z.svg", "z.png", "x.svg", "x.png"] {
        assert!(dir.path().join("profiles").join(f).is_file(), "missing {f}");
    }
}

#[test]
fn events_fire_before_their_step_and_are_recorded() {
    let mut cfg = example(&["run.steps=40", "run.equilibration_steps=50"]);
    let force = |g: f64| Event {
        at: EventTime::Step(0),
        actions: vec![Action::BodyForce([g, 0.0, 0.0])],
    };
    // 0: before step 30 (in equilibration); 1: at t = 0.1 = step 20 (0.005 × 20);
    // 2: before the first step; 3: at t = 0.1026, i.e. before step 21 (start time 0.105);
    // 4: after the last step (never fires).
    let at = [
        EventTime::Step(30),
        EventTime::Time(0.1),
        EventTime::Step(0),
        EventTime::Time(0.1026),
        EventTime::Step(90),
    ];
    for (k, t) in at.into_iter().enumerate() {
        cfg.plan.events.push(Event {
            at: t,
            ..force(k as f64 + 1.0)
        });
    }
    let mut reported = Vec::new();
    let out = run(&cfg, 1, &mut |p| {
        if let Some(i) = p.event {
            reported.push((i, p.done));
        }
    })
    .unwrap();
    assert_eq!(out.events_fired, [(2, 0), (1, 20), (3, 21), (0, 30)]);
    assert_eq!(reported, out.events_fired);
    // The last one applied (event 0, g = 1) is in force at the end, as a run-time control; the
    // spec keeps the configured value.
    assert_eq!(out.sim.controls().body_force, [1.0, 0.0, 0.0]);
    assert_eq!(out.sim.spec(), &cfg.sim);

    // Summary: the new keys, with a closed balance and no walls.
    let s: serde_json::Value = serde_json::from_str(&Summary::new(&out, 1).to_json()).unwrap();
    assert_eq!(s["wall_crossings"], 0);
    assert_eq!(s["solute_through_walls"], 0.0);
    assert!(s["solute_balance_error"].as_f64().unwrap().abs() < 1e-12);
    let fired = s["events_fired"].as_array().unwrap();
    assert_eq!(fired.len(), 4);
    assert_eq!(fired[1]["event"], 1);
    assert_eq!(fired[1]["step"], 20);
    assert!((fired[1]["time"].as_f64().unwrap() - 0.1).abs() < 1e-12);
    for key in [
        "solute_initial",
        "solute_final",
        "groups",
        "trajectory_hash",
    ] {
        assert!(s.get(key).is_some(), "summary lacks `{key}`");
    }
}

#[test]
fn events_and_profiles_leave_the_trajectory_alone_when_inert() {
    // Sampling profiles and applying a body force (ignored by fixed particles) must not change
    // the state: the trajectory hash equals that of the plain run.
    let plain = run_quiet(&example(&["run.steps=50", "run.equilibration_steps=0"]));
    let mut cfg = example(&["run.steps=50", "run.equilibration_steps=0"]);
    cfg.output.profiles.push(ProfileSpec {
        axis: 1,
        bins: 5,
        window: Some(0.1),
    });
    cfg.plan.events.push(Event {
        at: EventTime::Step(10),
        actions: vec![Action::BodyForce([0.0, 0.0, 0.5])],
    });
    let with = run_quiet(&cfg);
    assert_eq!(with.trajectory_hash, plain.trajectory_hash);
    // 5 samples over t ∈ (0, 0.25], windows of 0.1: 2 + 2 + 1 (partial).
    let s: Vec<u64> = with.profiles[0].windows.iter().map(|w| w.samples).collect();
    assert_eq!(s, [2, 2, 1]);
}
