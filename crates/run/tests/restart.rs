//! Checkpoint/restart: run(n₁ + n₂) and run(n₁) → checkpoint file → restart → run to n₁ + n₂ give
//! the same trajectory (hash over every particle's tag, position, velocity and φ bits) and the
//! same outputs (statistics, thermo log, profiles, events), for fixed particles, moving
//! particles, walls with a Dirichlet switch (an event before and one after the checkpoint), moving
//! walls, and multiscale split/merge — also when the restart runs on another thread count.

use mesomix_config::{Event, EventTime};
use mesomix_config::{RunConfig, load_file, parse_overrides};
use mesomix_engine::spec::Action;
use mesomix_run::checkpoint::{self, FILE_NAME};
use mesomix_run::profile::ProfileSpec;
use mesomix_run::runner::{CheckpointPlan, RunError, RunOptions, RunOutcome, run_session};
use std::path::{Path, PathBuf};

/// `examples/<name>.toml` with the overrides.
fn example(name: &str, set: &[String]) -> RunConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(format!("{name}.toml"));
    let overrides = parse_overrides(set).unwrap();
    load_file(&path, &overrides).unwrap_or_else(|e| panic!("{}", e.render(name, "")))
}

/// Run `cfg` on `threads` threads, writing the final checkpoint to `ckpt` when given, continuing
/// from `restart` when given.
fn session(
    cfg: &RunConfig,
    threads: usize,
    ckpt: Option<&Path>,
    restart: Option<&Path>,
) -> Result<RunOutcome, RunError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let opts = RunOptions {
        reports: 1,
        checkpoint: ckpt.map(|p| CheckpointPlan {
            path: p.to_owned(),
            every: 0,
        }),
        restart: restart.map(|p| checkpoint::read(p).unwrap()),
        ..RunOptions::default()
    };
    pool.install(|| run_session(cfg, |_| {}, opts, &mut |_| {}, &mut |_, _, _| Ok(())))
}

/// Full run of `equil + n1 + n2` steps vs `n1` steps + restart; returns both outcomes after
/// checking that everything a run reports is identical.
fn compare(
    name: &str,
    set: &[&str],
    equil: u64,
    n1: u64,
    n2: u64,
    threads: (usize, usize),
) -> (RunOutcome, RunOutcome) {
    compare_with(name, set, |_| {}, equil, n1, n2, threads)
}

/// [`compare`] with `tweak` applied to every configuration.
fn compare_with(
    name: &str,
    set: &[&str],
    tweak: impl Fn(&mut RunConfig),
    equil: u64,
    n1: u64,
    n2: u64,
    threads: (usize, usize),
) -> (RunOutcome, RunOutcome) {
    let with = |steps: u64| {
        let mut s: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        s.push(format!("run.equilibration_steps={equil}"));
        s.push(format!("run.steps={steps}"));
        let mut cfg = example(name, &s);
        cfg.output.profiles = vec![ProfileSpec {
            axis: 2,
            bins: 5,
            window: None,
        }];
        tweak(&mut cfg);
        cfg
    };
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join(FILE_NAME);
    let full = session(&with(n1 + n2), threads.0, None, None).unwrap();
    let first = session(&with(n1), threads.0, Some(&ckpt), None).unwrap();
    assert_eq!(first.counters.steps, equil + n1);
    let resumed = session(&with(n1 + n2), threads.1, None, Some(&ckpt)).unwrap();
    assert_eq!(resumed.counters.steps, equil + n1 + n2);
    assert_eq!(
        format!("{:016x}", resumed.trajectory_hash),
        format!("{:016x}", full.trajectory_hash),
        "{name}: restarted trajectory differs"
    );
    assert_eq!(resumed.counters, full.counters, "{name}: counters");
    assert_eq!(resumed.samples, full.samples);
    // Debug text compares f64 bits exactly and, unlike `==`, treats NaN (an empty bin, a
    // standard error from too few samples) as equal to itself.
    let same = |a: &dyn std::fmt::Debug, b: &dyn std::fmt::Debug, what: &str| {
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{name}: {what}");
    };
    same(&resumed.groups, &full.groups, "φ statistics");
    same(&resumed.thermo, &full.thermo, "thermo log");
    same(&resumed.averages, &full.averages, "averages");
    same(&resumed.estimates, &full.estimates, "error bars and drifts");
    same(&resumed.profiles, &full.profiles, "profiles");
    assert_eq!(resumed.events_fired, full.events_fired);
    assert_eq!(
        resumed.solute_through_walls.to_bits(),
        full.solute_through_walls.to_bits()
    );
    assert_eq!(
        resumed.solute_initial.to_bits(),
        full.solute_initial.to_bits()
    );
    (full, resumed)
}

#[test]
fn fixed_particles_restart_bit_identically() {
    compare("fixed_lattice", &[], 50, 120, 130, (2, 1));
}

#[test]
fn moving_particles_restart_bit_identically() {
    // The Sec. IV case 2 fluid at Δt = 0.05: neighbour-list builds (and re-sorts) on both sides
    // of the checkpoint.
    let (full, _) = compare("flow_case2", &["run.dt=0.05"], 40, 160, 150, (1, 2));
    assert!(full.counters.list_builds > 4, "{:?}", full.counters);
}

#[test]
fn walls_with_events_on_both_sides_of_the_checkpoint_restart_bit_identically() {
    // The Dirichlet switch of the upper wall fires at t = 2 (step 40, before the checkpoint at
    // step 70); an extra event after it raises the lower wall's φ.
    let set = ["event.0.at_time=2.0", "lattice.1.phi=0.5", "run.dt=0.05"];
    let later = |cfg: &mut RunConfig| {
        cfg.plan.events.push(Event {
            at: EventTime::Step(90),
            actions: vec![Action::WallPhi {
                lattice: 0,
                phi: 0.45,
            }],
        })
    };
    let (full, _) = compare_with("diffusion_walls", &set, later, 20, 50, 60, (2, 2));
    assert_eq!(full.events_fired, [(0, 40), (1, 90)]);
    assert!(full.solute_through_walls != 0.0);
}

#[test]
fn moving_walls_restart_bit_identically() {
    compare("couette", &[], 30, 60, 60, (2, 1));
}

#[test]
fn multiscale_split_merge_restarts_bit_identically() {
    // Melting start lattices: tens of splits and merges on each side of the checkpoint.
    let (full, _) = compare("multiscale_sec5", &["run.dt=0.02"], 0, 150, 150, (1, 2));
    assert!(
        full.counters.splits > 10 && full.counters.merges > 10,
        "{:?}",
        full.counters
    );
}

#[test]
fn a_restart_with_different_physics_is_refused_naming_the_keys() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join(FILE_NAME);
    let base = |extra: &[&str]| {
        let mut s = vec!["run.equilibration_steps=0".to_owned()];
        s.extend(extra.iter().map(|x| x.to_string()));
        example("fixed_lattice", &s)
    };
    session(&base(&["run.steps=20"]), 1, Some(&ckpt), None).unwrap();
    let c = checkpoint::read(&ckpt).unwrap();
    let err = mesomix_run::runner::check_restart(&base(&["run.steps=40", "run.dt=0.004"]), &c)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("run.dt: 0.005 in the checkpoint, 0.004 now"),
        "{err}"
    );
    let err = mesomix_run::runner::check_restart(&base(&["run.steps=10"]), &c)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("beyond run.equilibration_steps + run.steps = 10"),
        "{err}"
    );
    // Output keys and the run length may change.
    mesomix_run::runner::check_restart(&base(&["run.steps=40", "output.xyz_every=5"]), &c).unwrap();
}

/// A version-3 checkpoint (the engine's types in serde's derived form, before the transfer types
/// of version 4) still continues its run: `tests/data/couette_v3.mmx` was written by mesomix at
/// commit 0814d35 with `mesomix run examples/couette.toml --set run.equilibration_steps=10 --set
/// run.steps=30`. Up to the tag-ordered sums (`PairList::order_by_partner`), the restart ended at
/// that version's uninterrupted hash, aa98192e13e72b90 (tested so at c163fc0); the reordered sums
/// continue the same state along other bits. What stays testable: the v3 state reads back equal
/// through a version-4 encoding, and a run continued from the v3 file and one continued from a
/// version-4 file written from it are the same trajectory.
#[test]
fn a_version_3_checkpoint_continues_the_run_that_wrote_it() {
    let set = ["run.equilibration_steps=10".into(), "run.steps=60".into()];
    let cfg = example("couette", &set);
    let v3 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/couette_v3.mmx");
    let saved = checkpoint::read(&v3).unwrap();
    assert_eq!(saved.step, 40);
    let bytes = checkpoint::encode(&saved);
    let again = checkpoint::decode(&bytes, &v3).unwrap();
    assert_eq!(again.sim, saved.sim);
    let dir = tempfile::tempdir().unwrap();
    let v4 = dir.path().join(FILE_NAME);
    std::fs::write(&v4, &bytes).unwrap();
    let from_v3 = session(&cfg, 1, None, Some(&v3)).unwrap();
    let from_v4 = session(&cfg, 2, None, Some(&v4)).unwrap();
    assert_eq!(from_v3.trajectory_hash, from_v4.trajectory_hash);
    assert_eq!(from_v3.counters.steps, from_v4.counters.steps);
    assert_eq!(from_v3.samples, from_v4.samples);
}

/// A version-4 checkpoint (before the runner's thermodynamic series, `RunState::series`, of
/// version 5) continues its run bit for bit: `tests/data/couette_v4.mmx` was written by mesomix
/// at commit 3c260c1 with `mesomix run examples/couette.toml --set run.equilibration_steps=10
/// --set run.steps=30`; that version's uninterrupted run with `run.steps=60` ended at hash
/// 7caccd34548cf14d, which this version's uninterrupted run and the continuation must both reach.
/// Its configuration lacks `lattice.N.arrangement` (added since), which is read as the default.
#[test]
fn a_version_4_checkpoint_continues_the_run_that_wrote_it() {
    let set = ["run.equilibration_steps=10".into(), "run.steps=60".into()];
    let cfg = example("couette", &set);
    let v4 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/couette_v4.mmx");
    let saved = checkpoint::read(&v4).unwrap();
    assert_eq!(saved.step, 40);
    assert!(!saved.resolved_config.contains("arrangement"));
    let full = session(&cfg, 2, None, None).unwrap();
    let resumed = session(&cfg, 1, None, Some(&v4)).unwrap();
    assert_eq!(format!("{:016x}", full.trajectory_hash), "7caccd34548cf14d");
    assert_eq!(resumed.trajectory_hash, full.trajectory_hash);
    assert_eq!(resumed.counters, full.counters);
    assert_eq!(resumed.samples, full.samples);
    assert_eq!(
        format!("{:?}", resumed.groups),
        format!("{:?}", full.groups)
    );
    assert_eq!(
        format!("{:?}", resumed.thermo),
        format!("{:?}", full.thermo)
    );
}

#[test]
fn truncated_or_corrupted_checkpoints_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join(FILE_NAME);
    let bytes = small_checkpoint_in(&ckpt);
    checkpoint::decode(&bytes, &ckpt).unwrap();
    let cut = checkpoint::decode(&bytes[..bytes.len() - 7], &ckpt).unwrap_err();
    assert!(cut.to_string().contains("truncated"), "{cut}");
    let mut flipped = bytes.clone();
    let k = flipped.len() / 2;
    flipped[k] ^= 0x10;
    let bad = checkpoint::decode(&flipped, &ckpt).unwrap_err();
    assert!(bad.to_string().contains("checksum"), "{bad}");
    let other = checkpoint::decode(b"version = 1\n[run]\n", &ckpt).unwrap_err();
    assert!(other.to_string().contains("header"), "{other}");
    // No temporary file is left behind.
    assert!(!dir.path().join(format!("{FILE_NAME}.tmp")).exists());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]

    /// Corrupted bodies whose checksum was fixed up (so they reach the decoder) are refused with
    /// an error, never a panic or a huge allocation.
    #[test]
    fn mutated_checkpoint_bodies_never_panic(
        edits in proptest::collection::vec((0usize..1 << 20, proptest::prelude::any::<u8>()), 1..6),
        cut in 0usize..1 << 20,
    ) {
        use std::hash::Hasher;
        let bytes = small_checkpoint();
        let mut body = bytes[28..].to_vec();
        for (at, b) in edits {
            let k = at % body.len();
            body[k] = b;
        }
        body.truncate(body.len() - cut % body.len().max(1));
        let mut h = fnv::FnvHasher::default();
        h.write(&body);
        let mut file = bytes[..12].to_vec();
        file.extend_from_slice(&(body.len() as u64).to_le_bytes());
        file.extend_from_slice(&h.finish().to_le_bytes());
        file.extend_from_slice(&body);
        let _ = checkpoint::decode(&file, Path::new("fuzz.mmx"));
    }
}

/// The bytes of a 5-step fixed-lattice checkpoint (made once).
fn small_checkpoint() -> &'static [u8] {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        small_checkpoint_in(&dir.path().join(FILE_NAME))
    })
}

/// Write the checkpoint of a 5-step fixed-lattice run to `ckpt`; its bytes.
fn small_checkpoint_in(ckpt: &Path) -> Vec<u8> {
    let cfg = example(
        "fixed_lattice",
        &[
            "run.equilibration_steps=0".into(),
            "run.steps=5".into(),
            "run.sample_every=1".into(),
        ],
    );
    session(&cfg, 1, Some(ckpt), None).unwrap();
    std::fs::read(ckpt).unwrap()
}
