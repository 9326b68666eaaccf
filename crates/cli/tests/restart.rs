//! Crash safety end to end: SIGKILL at a random moment leaves a valid checkpoint from which the run
//! continues to the same trajectory as an uninterrupted run; SIGTERM writes a checkpoint and stops
//! with exit code 130; outputs are never overwritten without `--overwrite`; a restart with other
//! physics is refused before anything is written. Write faults: `tests/faults.rs`.

mod common;
use common::{checkpoint_step, hash_of, mesomix};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

/// `examples/flow_case2.toml`: 1000 moving particles (Sec. IV case 2).
fn flow_example() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/flow_case2.toml")
}

/// `mesomix run flow_case2 --out OUT` with the overrides (equilibration 0, sample every 10).
fn run_cmd(out: &Path, sets: &[String]) -> Command {
    let mut cmd = mesomix();
    cmd.arg("run")
        .arg(flow_example())
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(["--threads", "2"]);
    for s in ["run.equilibration_steps=0", "run.sample_every=10"] {
        cmd.args(["--set", s]);
    }
    for s in sets {
        cmd.args(["--set", s]);
    }
    cmd
}

/// Wait until `path` exists (the child is still running), at most 60 s.
fn wait_for(path: &Path, child: &mut Child) {
    let start = Instant::now();
    while !path.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before writing {}",
            path.display()
        );
        assert!(start.elapsed() < Duration::from_secs(60), "no checkpoint");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Restart from `ckpt` to `steps` into `out`; the uninterrupted run to `steps` into `reference`;
/// both must end in the same trajectory.
fn assert_restart_matches_uninterrupted(ckpt: &Path, steps: u64, root: &Path) {
    let (out, reference) = (root.join("resumed"), root.join("reference"));
    let set = vec![format!("run.steps={steps}")];
    let r = run_cmd(&out, &set)
        .arg("--restart")
        .arg(ckpt)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let f = run_cmd(&reference, &set).output().unwrap();
    assert!(f.status.success(), "{}", String::from_utf8_lossy(&f.stderr));
    assert_eq!(hash_of(&out), hash_of(&reference));
}

#[test]
fn sigkill_at_a_random_moment_then_restart_matches_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let killed = dir.path().join("killed");
    let every = 20;
    let mut child = run_cmd(
        &killed,
        &[
            "run.steps=1000000".into(),
            format!("output.checkpoint_every={every}"),
        ],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    let ckpt = killed.join("checkpoint.mmx");
    wait_for(&ckpt, &mut child);
    // A random moment 0.1–1.1 s later (often in the middle of a checkpoint write: they are
    // every 20 steps, a few per second).
    let nanos = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    std::thread::sleep(Duration::from_millis(100 + u64::from(nanos % 1000)));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    // The file is complete and valid (never torn), at a multiple of the interval.
    let step = checkpoint_step(&ckpt);
    assert!(step > 0 && step.is_multiple_of(every), "step {step}");
    assert_restart_matches_uninterrupted(&ckpt, step + 60, dir.path());
}

#[test]
fn sigterm_writes_a_checkpoint_and_exits_130() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stopped");
    let mut child = run_cmd(
        &out,
        &[
            "run.steps=1000000".into(),
            "output.checkpoint_every=50".into(),
        ],
    )
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let ckpt = out.join("checkpoint.mmx");
    wait_for(&ckpt, &mut child);
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("continue with --restart"), "{stderr}");
    // The checkpoint is the state where the run stopped (not only the last periodic one).
    let step = checkpoint_step(&ckpt);
    assert!(step > 0, "{stderr}");
    assert!(
        stderr.contains(&format!("stopped before step {step}")),
        "{stderr}"
    );
    assert_restart_matches_uninterrupted(&ckpt, step + 30, dir.path());
}

#[test]
fn existing_outputs_are_kept_unless_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let set = ["run.steps=20".to_owned()];
    assert!(run_cmd(&out, &set).status().unwrap().success());
    let before = std::fs::read(out.join("summary.json")).unwrap();
    let again = run_cmd(&out, &set).output().unwrap();
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success());
    assert!(
        stderr.contains("already holds the outputs of a run (summary.json")
            && stderr.contains("--overwrite"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), before);
    let forced = run_cmd(&out, &set).arg("--overwrite").output().unwrap();
    assert!(forced.status.success());
}

#[test]
fn a_restart_with_other_physics_is_refused_before_writing_anything() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("first");
    assert!(
        run_cmd(&first, &["run.steps=20".into()])
            .status()
            .unwrap()
            .success()
    );
    let second = dir.path().join("second");
    let r = run_cmd(
        &second,
        &["run.steps=40".into(), "fluid.temperature=1.5".into()],
    )
    .arg("--restart")
    .arg(first.join("checkpoint.mmx"))
    .output()
    .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(
        stderr.contains("fluid.temperature: 1.0 in the checkpoint, 1.5 now"),
        "{stderr}"
    );
    assert!(!second.exists(), "nothing may be written");
}
