//! End-to-end tests of the `mesomix` binary: exit codes, messages, and the summary.json contract.

use std::path::PathBuf;
use std::process::Command;

fn mesomix() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mesomix"))
}

/// Run `examples/NAME` quietly with `--set` overrides into a fresh directory; the directory and
/// the parsed summary.json.
fn run_example(name: &str, sets: &[&str]) -> (tempfile::TempDir, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let ex = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name);
    let mut cmd = mesomix();
    cmd.arg("run")
        .arg(&ex)
        .arg("--out")
        .arg(dir.path())
        .arg("--quiet");
    for s in sets {
        cmd.args(["--set", s]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    (dir, summary)
}

fn example() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/fixed_lattice.toml")
}

#[test]
fn check_accepts_the_example() {
    let out = mesomix().arg("check").arg(example()).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("ok (512 particles"));
}

#[test]
fn check_lists_every_problem_with_its_location_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(example())
        .unwrap()
        .replace("dt = 0.005", "dt = -0.005")
        .replace("phi = 0.25", "phi = 1.5")
        .replace("steps = 60000", "stpes = 60000");
    std::fs::write(&bad, text).unwrap();
    let out = mesomix().arg("check").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    for needle in [
        "run.dt",
        "lattice.0.phi",
        "run.stpes",
        "did you mean",
        "bad.toml:",
    ] {
        assert!(err.contains(needle), "missing `{needle}` in:\n{err}");
    }
}

#[test]
fn bad_override_is_reported_before_any_work() {
    let out = mesomix()
        .arg("run")
        .arg(example())
        .args(["--set", "run.dt=zero", "--quiet"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("run.dt"));
}

#[test]
fn run_writes_the_summary_contract() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let out = mesomix()
        .arg("run")
        .arg(example())
        .args([
            "--set",
            "run.steps=400",
            "--set",
            "run.equilibration_steps=0",
        ])
        .args(["--threads", "2", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(out_dir.join("summary.json")).unwrap();
    let s: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "particles",
        "steps",
        "seed",
        "threads",
        "wall_seconds",
        "particle_steps_per_second",
        "solute_initial",
        "solute_final",
        "phi_out_of_bounds",
        "trajectory_hash",
        "groups",
        "wall_crossings",
        "solute_through_walls",
        "solute_balance_error",
        "events_fired",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks `{key}`");
    }
    assert_eq!(s["wall_crossings"], 0);
    assert_eq!(s["solute_through_walls"], 0.0);
    assert!(s["solute_balance_error"].as_f64().unwrap().abs() < 1e-12);
    assert_eq!(s["events_fired"], serde_json::json!([]));
    // No [[profile]]: no profiles directory.
    assert!(!out_dir.join("profiles").exists());
    assert_eq!(s["particles"], 512);
    assert_eq!(s["steps"], 400);
    assert_eq!(s["threads"], 2);
    let g = &s["groups"][0];
    for key in [
        "mass",
        "count",
        "phi_mean",
        "phi_variance",
        "phi_variance_stderr",
        "phi_variance_eq31",
        "phi_variance_exact",
    ] {
        assert!(g.get(key).is_some(), "group lacks `{key}`");
    }
    // The variance's error comes with its own degrees of freedom (a number ≥ 1).
    let dof = g["phi_variance_dof"]
        .as_f64()
        .expect("phi_variance_dof is a number");
    assert!(dof >= 1.0, "phi_variance_dof = {dof}");
    assert_eq!(g["mass"], 25.0);
    for f in [
        "histogram_m25.csv",
        "phi_histogram.svg",
        "phi_histogram.png",
        "config.resolved.toml",
    ] {
        assert!(out_dir.join(f).is_file(), "missing {f}");
    }
}

#[test]
fn unknown_validation_is_an_error() {
    let out = mesomix().args(["validate", "nope"]).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("available: fig1, flow-equilibrium, taylor-green, viscosity")
    );
}

#[test]
fn unusable_counts_lengths_seeds_masses_and_outputs_are_refused() {
    for (args, want) in [
        (
            &["validate", "fig1", "--threads", "0"][..],
            "thread counts must be at least 1",
        ),
        (
            &["run", "examples/fixed_lattice.toml", "--threads", "0"][..],
            "thread counts must be at least 1",
        ),
        (
            &["validate", "diffusion-walls", "--replicas", "1"][..],
            "at least 2 are needed, since the scatter between replicas is the sampling error",
        ),
        (
            &["run", "examples/fixed_lattice.toml", "--out", "README.md"][..],
            "the output directory README.md is a file, not a directory",
        ),
        (
            &["validate", "diffusion-walls", "--width", "0"][..],
            "0 is not a usable length: give a positive number",
        ),
        (
            &["validate", "viscosity", "--seed", "18446744073709551615"][..],
            "is not in 0..=1000000000000",
        ),
        (
            &["validate", "viscosity", "--mass", "25"][..],
            "only fig1 (25, 100, 200), structure-factor (100, 25) and diffusion-walls",
        ),
        (
            &["validate", "structure-factor", "--mass", "200"][..],
            "--mass 200 does not apply to `validate structure-factor`: it takes 100 or 25",
        ),
        (
            &["validate", "fig1", "--antithetic"][..],
            "--antithetic does not apply to `validate fig1`: only multiscale-equilibrium",
        ),
        (
            &["validate", "couette", "--dt", "0.01"][..],
            "--dt does not apply to `validate couette`: only multiscale-equilibrium",
        ),
        (
            &["validate", "multiscale-equilibrium", "--dt", "0.05"][..],
            "Δt = 0.05 is outside (0, 0.02]; give a time step such as 0.01",
        ),
        (
            &["validate", "multiscale-equilibrium", "--diffusivity", "0"][..],
            "D = 0 is outside (0, 4]; give a diffusivity such as 2",
        ),
        (
            &[
                "validate",
                "multiscale-equilibrium",
                "--equilibration",
                "1e6",
            ][..],
            "outside [0, 100000]; give a time such as 1000",
        ),
        (
            &["validate", "fig1", "--solute-integrator", "groot_warren"][..],
            "--solute-integrator does not apply to `validate fig1`: only multiscale-equilibrium",
        ),
        (
            &[
                "validate",
                "multiscale-equilibrium",
                "--solute-integrator",
                "verlet",
            ][..],
            "invalid value 'verlet' for '--solute-integrator <INTEGRATOR>'",
        ),
    ] {
        let out = mesomix()
            .args(args)
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(want),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn unstable_run_stops_with_a_diagnosis_and_a_last_frame() {
    // Δt = 20 moves thermal particles (v ≈ 0.1) by ~2 in the first steps and the SPH pressure
    // forces blow up: the run must stop with the step, the particle and what happened, and
    // leave the state in last_frame.xyz. Before it starts, it is warned that Δt exceeds the
    // acoustic limit 0.25 h/c = 0.25 × 6 / 5 = 0.3 (and the viscous one, 0.125 × 6² × 0.8 /
    // 1.967 = 1.830, and the solute's, 0.125 × 6² × 0.8 / 1 = 3.6).
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let flow = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/flow_case2.toml");
    let out = mesomix()
        .arg("run")
        .arg(flow)
        .args([
            "--set",
            "run.dt=20",
            "--set",
            "run.equilibration_steps=0",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("step ") && err.contains("particle "), "{err}");
    assert!(out_dir.join("last_frame.xyz").is_file(), "{err}");
    assert!(
        err.contains("warning: run.dt = 20 exceeds the acoustic time-step limit 0.3 (0.25 h/c")
            && err.contains("exceeds the viscous time-step limit 1.83 (")
            && err.contains("exceeds the solute diffusion time-step limit 3.6 ("),
        "{err}"
    );
}

#[test]
fn wall_examples_run_and_write_profiles_events_and_the_wall_summary() {
    // The Couette example, shortened, with an event that changes the wall velocity: the profile
    // windows, the event record and the wall keys of summary.json all appear.
    let (dir, summary) = run_example(
        "couette.toml",
        &[
            "run.equilibration_steps=10",
            "run.steps=40",
            "profile.0.window=1.0",
            "event=[{at_step = 20, set = { \"lattice.2.wall_velocity\" = [0.5, 0.0, 0.0] }}]",
        ],
    );
    let csv = std::fs::read_to_string(dir.path().join("profiles/z_0.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("# window 0"));
    assert_eq!(
        lines.next().unwrap(),
        "x,count,density,phi,phi_stderr,vx,vy,vz,h"
    );
    assert_eq!(lines.count(), 16);
    assert!(dir.path().join("profiles/z_1.csv").exists());
    assert_eq!(summary["wall_crossings"], 0);
    assert!(summary["solute_through_walls"].is_number());
    assert_eq!(summary["events_fired"][0]["step"], 20);
}

#[test]
fn run_writes_trajectories_and_reports_an_unwritable_one_by_path() {
    let dir = tempfile::tempdir().unwrap();
    let ex = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/couette.toml");
    let sets = [
        "--set",
        "run.equilibration_steps=10",
        "--set",
        "run.steps=20",
        "--set",
        "output.xyz_every=10",
        "--set",
        "output.vtk_every=10",
    ];
    let out = mesomix()
        .arg("run")
        .arg(&ex)
        .arg("--out")
        .arg(dir.path())
        .args(sets)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains(
            "trajectory: trajectory.xyz (3 frames), trajectory.pvd + vtk/frame_<step>.vtp (3 frames)"
        ),
        "{err}"
    );
    let xyz = std::fs::read_to_string(dir.path().join("trajectory.xyz")).unwrap();
    assert_eq!(xyz.matches("pbc=\"T T F\"").count(), 3);
    assert!(xyz.contains(" Step=10\n") && xyz.contains(" Step=30\n"));
    for f in ["trajectory.pvd", "vtk/frame_10.vtp", "vtk/frame_30.vtp"] {
        assert!(dir.path().join(f).is_file(), "missing {f}");
    }

    // A directory where trajectory.xyz should go: a clear error naming it, before any step.
    let dir = tempfile::tempdir().unwrap();
    let blocked = dir.path().join("trajectory.xyz");
    std::fs::create_dir(&blocked).unwrap();
    let out = mesomix()
        .arg("run")
        .arg(&ex)
        .arg("--out")
        .arg(dir.path())
        .args(sets)
        .arg("--quiet")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.trim(),
        format!(
            "error: cannot write {}: Is a directory (os error 21)\nno checkpoint at {} (none was \
             written yet, or it was removed): the run must start again",
            blocked.display(),
            dir.path().join("checkpoint.mmx").display()
        )
    );
    assert!(!dir.path().join("summary.json").exists());
}

#[test]
fn multiscale_example_splits_merges_and_reports_conservation() {
    let (_dir, summary) = run_example(
        "multiscale_sec5.toml",
        &[
            "run.equilibration_steps=0",
            "run.steps=30",
            "profile.0.window=0.1",
        ],
    );
    // The start lattice puts the first fine layer (z = 2.5) in the coarsening zone of the
    // z = 4.5 interface: those particles merge in the first step.
    assert!(summary["merges"].as_u64().unwrap() > 0, "{summary}");
    assert!(summary["splits"].is_u64());
    let (m0, m1) = (
        summary["mass_initial"].as_f64().unwrap(),
        summary["mass_final"].as_f64().unwrap(),
    );
    assert!((m1 - m0).abs() <= 1e-12 * m0);
    assert!(summary["momentum_initial"].is_array());
}

#[cfg(not(feature = "h5md"))]
#[test]
fn h5md_output_without_the_feature_is_refused_with_the_rebuild_command() {
    let out = mesomix()
        .arg("check")
        .arg(example())
        .args(["--set", "output.h5md_every=10"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("h5md_every = 10, but this mesomix was built without H5MD support")
            && err.contains("--features h5md"),
        "{err}"
    );
}

#[test]
fn an_output_directory_that_cannot_be_created_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a_file");
    std::fs::write(&file, "not a directory").unwrap();
    let out_dir = file.join("out");
    let out = mesomix()
        .arg("run")
        .arg(example())
        .arg("--out")
        .arg(&out_dir)
        .args(["--set", "run.steps=10", "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("cannot write {}", out_dir.display()))
            && err.contains("Not a directory"),
        "{err}"
    );
}

#[test]
fn multiscale_diffusion_smoke_run_writes_its_outputs_and_follows_the_exact_series() {
    // `--smoke`: W = 25, 2 replicas, target t = 20 after the switch, a short steady-state run,
    // the cost comparison (≈ 10 s on 2 cores). It checks the plumbing and the early profile, not
    // the acceptance, so the exit code may be 1 (some tolerance of the table missed) but the run
    // must finish and write its files.
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "validate",
        "multiscale-diffusion",
        "--smoke",
        "--width",
        "25",
        "--replicas",
        "2",
    ];
    let out = mesomix()
        .args(args)
        .args(["--threads", "2", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("Speed-up"));
    for ext in ["md", "json", "svg", "png"] {
        let f = dir.path().join(format!("multiscale_diffusion.{ext}"));
        assert!(f.is_file(), "missing {}", f.display());
    }
    // Every check carries a verdict, and `--replot` judges the stored measurements again to
    // the same table without running anything.
    let md = std::fs::read_to_string(dir.path().join("multiscale_diffusion.md")).unwrap();
    assert!(md.contains("**Verdict: "), "{md}");
    let again = mesomix()
        .args(args)
        .args(["--replot", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(again.status.code(), out.status.code());
    assert_eq!(
        std::fs::read_to_string(dir.path().join("multiscale_diffusion.md")).unwrap(),
        md
    );
    let r: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("multiscale_diffusion.json")).unwrap(),
    )
    .unwrap();
    let d = &r["diffusion"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    // The fluid spans 20 < z < 181.25 (the coarse lattice's wall plane), binned by 5 on the fine
    // side and 6.25 on the coarse side: 16 + 13 bins.
    assert_eq!(f(&d["length"]), 161.25);
    let steady = &d["steady"];
    let z = steady["z"].as_array().unwrap();
    assert_eq!(z.len(), 29);
    assert_eq!(f(&z[15]), 97.5);
    assert_eq!(f(&z[16]), 103.125);
    // The steady exact value is the line 0.4 + 0.2 (z − 20)/161.25 at the particles' mean
    // position in each bin, which lies within half a bin (≤ 3.125) of the centre: ≤ 0.0039.
    for (zb, e) in z.iter().zip(steady["exact"].as_array().unwrap()) {
        let line = 0.4 + 0.2 * (f(zb) - 20.0) / 161.25;
        assert!((f(e) - line).abs() <= 0.004, "z = {zb}: {e} vs {line}");
    }
    // Profiles against the exact series: for pure noise RMS²/σ² (29 bins, 2 replicas: mean and
    // difference of two normals are independent) follows F(29, 29), whose 99.9 % quantile is
    // 3.29, i.e. RMS ≤ 1.81 σ; on top of that the 1 % of Δφ the acceptance allows.
    for row in [&d["rows"][0], steady] {
        let (rms, sampling) = (f(&row["rms"]), f(&row["sampling"]));
        assert!(sampling > 0.0 && sampling < 0.1, "{row}");
        assert!(
            rms <= 1.9 * sampling + 0.01,
            "rms {rms} vs sampling {sampling}"
        );
    }
    // Step across the interface (t = 20: still the equilibrium at 0.4 there). Each side of the
    // band holds about one bin's worth of particles, so the step's standard error is about
    // √2 × the RMS bin error; 4 of those (the replica scatter itself has one degree of freedom).
    let sigma = 2f64.sqrt() * f(&d["rows"][0]["sampling"]);
    for s in d["interface_steps"].as_array().unwrap() {
        let step = f(&s["step"]) / 0.2;
        assert!(step.abs() <= 4.0 * sigma, "step {step} vs σ {sigma}");
    }
    // Walls: no crossing, the solute that entered through them accounts for the change.
    assert_eq!(d["wall_crossings"].as_u64(), Some(0));
    assert!(f(&d["solute_balance"]) < 1e-12);
    // Cost: 400 + 208 fluid particles (± a split or merge) against 800 all fine.
    let c = &r["cost"];
    let ms = f(&c["multiscale"]["fluid_particles"]);
    assert!((600.0..=616.0).contains(&ms), "{c}");
    assert_eq!(f(&c["all_fine"]["fluid_particles"]), 800.0);
    assert_eq!(c["multiscale"]["wall_particles"].as_u64(), Some(148));
    assert!(f(&c["speedup"]).is_finite() && f(&c["speedup"]) > 0.0);
}

#[test]
fn multiscale_sec6_example_switches_the_coarse_wall_and_keeps_the_balances() {
    // The paper's Sec. VI across a resolution interface, shortened: the event switches lattice 3
    // (the coarse upper wall) at t = 1 (step 20); mass is conserved exactly by splits and merges,
    // and the solute that entered through the walls accounts for the change.
    let (_dir, summary) = run_example(
        "multiscale_sec6.toml",
        &[
            "run.equilibration_steps=10",
            "run.steps=30",
            "event.0.at_time=1.0",
            "run.sample_every=5",
            "profile.0.window=0.5",
        ],
    );
    // Fluid: 10·10·16 fine (m = 100) and 8·8·13 coarse (m = 200) particles.
    assert_eq!(summary["mass_initial"], 1600.0 * 100.0 + 832.0 * 200.0);
    assert_eq!(summary["events_fired"][0]["step"], 20);
    assert_eq!(summary["wall_crossings"], 0);
    assert!(summary["solute_balance_error"].as_f64().unwrap() < 1e-12);
    assert_eq!(summary["mass_initial"], summary["mass_final"]);
}

/// The reference fluid at 800³ = 5.12×10⁸ particles (`examples/flow_case2.toml` scaled up).
const HUGE: [&str; 3] = [
    "box.lengths=[4000.0,4000.0,4000.0]",
    "lattice.0.hi=[4000.0,4000.0,4000.0]",
    "lattice.0.cells=[800,800,800]",
];

fn flow_example() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/flow_case2.toml")
}

#[test]
fn check_prints_the_estimated_peak_memory() {
    let out = mesomix().arg("check").arg(flow_example()).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    // 1000 particles × (store + integrator), ~38 pairs each, the checkpoint buffer, the program.
    assert!(
        text.contains("estimated peak memory: ")
            && text.contains("1000 particles × 273 B")
            && text.contains("pairs × 91 B"),
        "{text}"
    );
}

#[test]
fn a_run_that_cannot_fit_is_refused_at_once_with_the_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("huge");
    let mut cmd = mesomix();
    cmd.arg("run")
        .arg(flow_example())
        .arg("--out")
        .arg(&out_dir);
    for s in HUGE {
        cmd.args(["--set", s]);
    }
    let start = std::time::Instant::now();
    let out = cmd.output().unwrap();
    let secs = start.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(secs < 5.0, "took {secs} s");
    assert!(
        err.contains("this run needs about ")
            && err.contains(" TiB of memory, more than the")
            && err.contains("512000000 particles × 273 B")
            && err.contains("lattice.N.cells")
            && err.contains("--force"),
        "{err}"
    );
    assert!(
        !out_dir.exists(),
        "a refused run wrote {}",
        out_dir.display()
    );
    // `check` accepts the file (it is valid) and says that `run` will refuse it.
    let mut cmd = mesomix();
    cmd.arg("check").arg(flow_example());
    for s in HUGE {
        cmd.args(["--set", s]);
    }
    let out = cmd.output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains("estimated peak memory: ") && text.contains("will refuse it"),
        "{text}"
    );
}

/// Started by mpirun with several processes, a build that runs on one process refuses before it
/// writes anything, instead of running the whole system once per process into one directory.
#[test]
fn several_mpi_processes_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let out = mesomix()
        .arg("run")
        .arg(flow_example())
        .arg("--out")
        .arg(&out_dir)
        .env("OMPI_COMM_WORLD_SIZE", "3")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("one of 3 MPI processes") && err.contains("without mpirun"),
        "{err}"
    );
    assert!(!out_dir.exists());
    // One process of an MPI job is an ordinary run.
    let out = mesomix()
        .args(["check"])
        .arg(flow_example())
        .env("OMPI_COMM_WORLD_SIZE", "1")
        .output()
        .unwrap();
    assert!(out.status.success());
}
