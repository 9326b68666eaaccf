//! Fault injection on every writer, end to end through the binary (issue #16).
//!
//! A write fault is injected at one file by a symlink from the name the writer opens to
//! `/dev/full`, where every write fails with ENOSPC exactly as on a full disk: `NAME.tmp` for the
//! files written atomically (checkpoint, VTK frames, the `.pvd`, `summary.json`, profiles),
//! `trajectory.xyz` itself for the appended trajectory. Each case starts from a good checkpoint at
//! step 40 in the output directory and continues it to step 100 there, so that there is
//! something earlier to lose. Expected every time: exit code 1, the failing file and the reason
//! named, the last good checkpoint named and intact (it reads back, and a continuation from it
//! matches an uninterrupted run), the files written before the fault unchanged, no `.tmp` left.
//!
//! Also here: the output directory removed mid-run, and corrupted or truncated checkpoints given
//! to `--restart` (every byte position and every length are in `crates/run/tests/checkpoint_faults.rs`).
//! `scripts/faults.sh` repeats the disk cases on a real size-limited file system and adds a
//! file system turned read-only mid-run.

mod common;
use common::{checkpoint_step, hash_of};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `examples/flow_case2.toml` (1000 moving particles) with a 5-bin z profile, written to `dir`.
fn config(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/flow_case2.toml"),
    )
    .unwrap();
    let path = dir.join("case.toml");
    std::fs::write(
        &path,
        format!("{text}\n[[profile]]\naxis = \"z\"\nbins = 5\nwindow = 0.2\n"),
    )
    .unwrap();
    path
}

/// `mesomix run CONFIG --out OUT` (2 threads, no equilibration, a sample every 10 steps) with
/// the overrides and extra arguments.
fn run(cfg: &Path, out: &Path, sets: &[&str], extra: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mesomix"));
    cmd.arg("run")
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--threads", "2"]);
    for s in ["run.equilibration_steps=0", "run.sample_every=10"]
        .iter()
        .chain(sets)
    {
        cmd.args(["--set", s]);
    }
    cmd.args(extra).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The files under `dir` (relative paths) with their bytes, `.tmp` files and symlinks included.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let meta = std::fs::symlink_metadata(&p).unwrap();
            if meta.is_dir() {
                stack.push(p);
            } else if meta.is_file() {
                out.push((
                    p.strip_prefix(dir).unwrap().to_owned(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

/// One write fault: a good 40-step run in `root/NAME`, then its continuation to step 100 in the
/// same directory with `link` (relative to it) pointing at /dev/full. Returns the failed
/// continuation's stderr after the common checks.
fn write_fault(root: &Path, name: &str, link: &str, named: &str, sets: &[&str]) -> String {
    let cfg = config(root);
    let out = root.join(name);
    let first = run(&cfg, &out, &["run.steps=40"], &[]);
    assert!(first.status.success(), "{}", stderr(&first));
    let before = snapshot(&out);
    let link_path = out.join(link);
    std::fs::create_dir_all(link_path.parent().unwrap()).unwrap();
    std::os::unix::fs::symlink("/dev/full", &link_path).unwrap();
    let ckpt = out.join("checkpoint.mmx");
    let resume = root.join(format!("{name}-resume.mmx"));
    std::fs::copy(&ckpt, &resume).unwrap();
    let mut all = vec!["run.steps=100"];
    all.extend_from_slice(sets);
    let r = run(
        &cfg,
        &out,
        &all,
        &["--restart", resume.to_str().unwrap(), "--overwrite"],
    );
    let err = stderr(&r);
    assert_eq!(r.status.code(), Some(1), "{name}: {err}");
    assert!(
        err.contains(&format!(
            "cannot write {}: No space left on device",
            out.join(named).display()
        )),
        "{name}: {err}"
    );
    assert!(!err.contains("panicked"), "{name}: {err}");
    // The last good checkpoint is named with its step, and is that step's valid checkpoint.
    let step = checkpoint_step(&ckpt);
    assert!(
        err.contains(&format!(
            "the last good checkpoint is {} (step {step})",
            ckpt.display()
        )),
        "{name}: {err}"
    );
    // Nothing written before the fault is lost: every earlier file is still there, complete
    // (the continuation replaces some of them atomically before the fault), and the file whose
    // write failed keeps its earlier content.
    let _ = std::fs::remove_file(&link_path);
    let after = snapshot(&out);
    for (path, bytes) in &before {
        let now = after.iter().find(|(p, _)| p == path);
        assert!(now.is_some(), "{name}: {} is gone", path.display());
        assert!(
            !now.unwrap().1.is_empty() || bytes.is_empty(),
            "{name}: {} was emptied",
            path.display()
        );
        if path == Path::new(named) {
            assert_eq!(&now.unwrap().1, bytes, "{name}: {named} changed");
        }
    }
    assert!(
        !after
            .iter()
            .any(|(p, _)| p.to_string_lossy().ends_with(".tmp")),
        "{name}: a .tmp file was left: {:?}",
        after.iter().map(|(p, _)| p).collect::<Vec<_>>()
    );
    // The checkpoint it named continues to the uninterrupted run's trajectory.
    let cont = root.join(format!("{name}-continued"));
    let c = run(&cfg, &cont, &all, &["--restart", ckpt.to_str().unwrap()]);
    assert!(c.status.success(), "{name}: {}", stderr(&c));
    let reference = root.join("reference");
    if !reference.join("summary.json").exists() {
        let f = run(&cfg, &reference, &all, &[]);
        assert!(f.status.success(), "{}", stderr(&f));
    }
    assert_eq!(hash_of(&cont), hash_of(&reference), "{name}");
    err
}

#[test]
fn a_full_disk_at_each_writer_is_named_and_loses_nothing() {
    if !Path::new("/dev/full").exists() {
        panic!("/dev/full is missing: these fault injections need Linux");
    }
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    // A periodic checkpoint (at step 60).
    write_fault(
        root,
        "checkpoint",
        "checkpoint.mmx.tmp",
        "checkpoint.mmx",
        &["output.checkpoint_every=20"],
    );
    // A trajectory frame (XYZ, appended: the first frame of the continuation, step 50).
    write_fault(
        root,
        "xyz",
        "trajectory.xyz",
        "trajectory.xyz",
        &["output.xyz_every=10"],
    );
    // A VTK frame and the collection file.
    write_fault(
        root,
        "vtk",
        "vtk/frame_70.vtp.tmp",
        "vtk/frame_70.vtp",
        &["output.vtk_every=10"],
    );
    write_fault(
        root,
        "pvd",
        "trajectory.pvd.tmp",
        "trajectory.pvd",
        &["output.vtk_every=10"],
    );
    // The final outputs: the summary and a profile (after the final checkpoint, at step 100).
    let err = write_fault(root, "summary", "summary.json.tmp", "summary.json", &[]);
    assert!(err.contains("(step 100)"), "{err}");
    write_fault(
        root,
        "profile",
        "profiles/z_0.csv.tmp",
        "profiles/z_0.csv",
        &[],
    );
}

#[test]
fn an_output_directory_removed_mid_run_stops_it_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path());
    for (case, sets) in [
        (
            "checkpoints",
            ["output.checkpoint_every=20", "output.xyz_every=0"],
        ),
        (
            "frames",
            ["output.checkpoint_every=0", "output.xyz_every=5"],
        ),
    ] {
        let out = dir.path().join(case);
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_mesomix"));
        cmd.arg("run")
            .arg(&cfg)
            .arg("--out")
            .arg(&out)
            .args(["--quiet", "--threads", "1"]);
        for s in [
            "run.equilibration_steps=0",
            "run.steps=10000000",
            sets[0],
            sets[1],
        ] {
            cmd.args(["--set", s]);
        }
        let mut child = cmd.stderr(Stdio::piped()).spawn().unwrap();
        let start = Instant::now();
        let marker = out.join(if case == "frames" {
            "trajectory.xyz"
        } else {
            "checkpoint.mmx"
        });
        while !marker.exists() {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "{case}: nothing written"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(200));
        remove_while_written(&out);
        // It must stop by itself within seconds (the next checkpoint or frame).
        let deadline = Instant::now() + Duration::from_secs(60);
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if Instant::now() > deadline {
                child.kill().unwrap();
                panic!("{case}: the run went on writing into a removed directory");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(1), "{case}: {err}");
        assert!(
            err.contains(&format!("cannot write {}", out.display())),
            "{case}: {err}"
        );
        let reason = if case == "frames" {
            "the file (or the output directory) was removed during the run"
        } else {
            "No such file or directory"
        };
        assert!(err.contains(reason), "{case}: {err}");
        assert!(err.contains("no checkpoint at"), "{case}: {err}");
        assert!(!err.contains("panicked"), "{case}: {err}");
    }
}

#[test]
fn a_corrupted_or_truncated_checkpoint_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path());
    let out = dir.path().join("good");
    let r = run(&cfg, &out, &["run.steps=20"], &[]);
    assert!(r.status.success(), "{}", stderr(&r));
    let good = std::fs::read(out.join("checkpoint.mmx")).unwrap();
    let n = good.len();
    let mut cases: Vec<(String, Vec<u8>)> = Vec::new();
    // Magic, version, length, checksum, body start, middle, end.
    for p in [0, 9, 13, 21, 28, n / 2, n - 1] {
        let mut b = good.clone();
        b[p] ^= 0x5a;
        cases.push((format!("byte {p} changed"), b));
    }
    for len in [0, 27, 28, n / 2, n - 1] {
        cases.push((format!("truncated to {len} bytes"), good[..len].to_vec()));
    }
    for (k, (what, bytes)) in cases.iter().enumerate() {
        let bad = dir.path().join(format!("bad{k}.mmx"));
        std::fs::write(&bad, bytes).unwrap();
        let new = dir.path().join(format!("new{k}"));
        let r = run(
            &cfg,
            &new,
            &["run.steps=40"],
            &["--restart", bad.to_str().unwrap()],
        );
        let err = stderr(&r);
        assert_eq!(r.status.code(), Some(1), "{what}: {err}");
        assert!(
            err.contains(&format!(
                "{} is not a valid mesomix checkpoint",
                bad.display()
            )),
            "{what}: {err}"
        );
        assert!(!err.contains("panicked"), "{what}: {err}");
        assert!(
            !new.exists(),
            "{what}: a refused restart wrote {}",
            new.display()
        );
        // `mesomix checkpoint` says the same.
        let c = Command::new(env!("CARGO_BIN_EXE_mesomix"))
            .arg("checkpoint")
            .arg(&bad)
            .output()
            .unwrap();
        assert_eq!(c.status.code(), Some(1), "{what}");
        assert!(
            stderr(&c).contains("is not a valid mesomix checkpoint"),
            "{what}"
        );
    }
    // And the good one is described.
    let c = Command::new(env!("CARGO_BIN_EXE_mesomix"))
        .arg("checkpoint")
        .arg(out.join("checkpoint.mmx"))
        .output()
        .unwrap();
    assert!(c.status.success());
    let text = String::from_utf8_lossy(&c.stdout);
    assert!(
        text.contains("a valid mesomix checkpoint") && text.contains("at step 20, 1000 particles"),
        "{text}"
    );
}

/// Remove `dir` while a run writes into it: the run may create a file between the listing and the
/// `rmdir` (ENOTEMPTY), so try again until the directory is gone.
fn remove_while_written(dir: &Path) {
    for _ in 0..500 {
        match std::fs::remove_dir_all(dir) {
            Ok(()) => return,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return,
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    }
    panic!("{} could not be removed", dir.display());
}
