//! The trajectory writers on their triggers, in Rust alone: which steps get frames (phase,
//! `every`), whole frames on disk after every write (a killed run leaves whole frames and a
//! valid `.pvd`), no effect on the trajectory, and clear errors naming the path.

use mesomix_config::{RunConfig, load_file, parse_overrides};
use mesomix_engine::sim::Simulation;
use mesomix_run::runner::{RunError, run, run_with_observer};
use mesomix_run::trajectory::TrajectoryWriter;
use std::path::Path;

/// The Couette example (walls, moving fluid), 10 + 20 steps, with `extra` overrides.
fn config(extra: &[&str]) -> RunConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/couette.toml");
    let sets: Vec<String> = ["run.steps=20", "run.equilibration_steps=10"]
        .iter()
        .chain(extra)
        .map(|s| s.to_string())
        .collect();
    load_file(&path, &parse_overrides(&sets).unwrap()).unwrap()
}

/// The `Step=` of every frame header in an XYZ text, checking that each frame is whole.
fn xyz_steps(text: &str) -> Vec<u64> {
    let lines: Vec<&str> = text.lines().collect();
    let mut steps = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        let n: usize = lines[k].trim().parse().expect("particle count line");
        let header = lines[k + 1];
        let step = header
            .split(' ')
            .find_map(|f| f.strip_prefix("Step="))
            .expect("Step= in the header");
        steps.push(step.parse().unwrap());
        assert!(k + 2 + n <= lines.len(), "truncated frame");
        for l in &lines[k + 2..k + 2 + n] {
            assert_eq!(l.split(' ').count(), 12, "{l}");
        }
        k += 2 + n;
    }
    assert!(text.is_empty() || text.ends_with('\n'));
    steps
}

/// The `file` attributes of a `.pvd`, checking that it is a complete document.
fn pvd_files(text: &str) -> Vec<String> {
    assert!(text.starts_with("<?xml"), "{text}");
    assert!(text.trim_end().ends_with("</VTKFile>"), "{text}");
    text.lines()
        .filter_map(|l| l.split("file=\"").nth(1))
        .map(|r| r.split('"').next().unwrap().to_owned())
        .collect()
}

fn run_writing(cfg: &RunConfig, dir: &Path, check_on_disk: bool) -> Result<Vec<u64>, RunError> {
    let mut w = TrajectoryWriter::new(dir, &cfg.output, &cfg.sim.sim_box)?;
    let mut steps = Vec::new();
    let mut observe = |sim: &Simulation, step, phase| {
        if w.maybe_write(sim, step, phase)? {
            steps.push(step);
            if check_on_disk {
                // What a run killed now would leave: whole frames and a valid collection.
                let (xyz, vtk) = w.frames();
                if cfg.output.xyz_every > 0 {
                    let text = std::fs::read_to_string(dir.join("trajectory.xyz")).unwrap();
                    assert_eq!(xyz_steps(&text).len() as u64, xyz);
                }
                if cfg.output.vtk_every > 0 {
                    let text = std::fs::read_to_string(dir.join("trajectory.pvd")).unwrap();
                    let files = pvd_files(&text);
                    assert_eq!(files.len(), vtk);
                    assert!(files.iter().all(|f| dir.join(f).is_file()));
                }
            }
        }
        Ok(())
    };
    run_with_observer(cfg, |_| {}, 1, &mut |_| {}, &mut observe)?;
    let files = w.finish()?;
    assert!(files.iter().all(|f| f.is_file()), "{files:?}");
    Ok(steps)
}

#[test]
fn frames_are_written_on_their_triggers_and_whole_after_each_write() {
    // Default phase: production only, from step equilibration_steps = 10 on.
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(&["output.xyz_every=5", "output.vtk_every=10"]);
    let steps = run_writing(&cfg, dir.path(), true).unwrap();
    assert_eq!(steps, [10, 15, 20, 25, 30]);
    let xyz = std::fs::read_to_string(dir.path().join("trajectory.xyz")).unwrap();
    assert_eq!(xyz_steps(&xyz), [10, 15, 20, 25, 30]);
    let pvd = std::fs::read_to_string(dir.path().join("trajectory.pvd")).unwrap();
    assert_eq!(
        pvd_files(&pvd),
        ["vtk/frame_10.vtp", "vtk/frame_20.vtp", "vtk/frame_30.vtp"]
    );
    assert!(pvd.contains("timestep=\"0.5\"") && pvd.contains("timestep=\"1.5\""));
    let mut names: Vec<String> = std::fs::read_dir(dir.path().join("vtk"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["frame_10.vtp", "frame_20.vtp", "frame_30.vtp"]);

    // `all`: from the initial state on; only the XYZ format on, so no VTK files.
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(&["output.xyz_every=7", "output.trajectory_phase=all"]);
    assert_eq!(
        run_writing(&cfg, dir.path(), true).unwrap(),
        [0, 7, 14, 21, 28]
    );
    assert!(!dir.path().join("trajectory.pvd").exists());
    assert!(!dir.path().join("vtk").exists());

    // Both off (the default): nothing is written, not even the directory.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("none");
    assert!(run_writing(&config(&[]), &out, false).unwrap().is_empty());
    assert!(!out.exists());
}

#[test]
fn writing_trajectories_does_not_change_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(&[
        "output.xyz_every=1",
        "output.vtk_every=3",
        "output.trajectory_phase=all",
    ]);
    let mut w = TrajectoryWriter::new(dir.path(), &cfg.output, &cfg.sim.sim_box).unwrap();
    let with = run_with_observer(&cfg, |_| {}, 1, &mut |_| {}, &mut |s, k, p| {
        w.maybe_write(s, k, p).map(|_| ())
    })
    .unwrap();
    w.finish().unwrap();
    let without = run(&cfg, 1, &mut |_| {}).unwrap();
    assert_eq!(with.trajectory_hash, without.trajectory_hash);
    assert_eq!(
        xyz_steps(&std::fs::read_to_string(dir.path().join("trajectory.xyz")).unwrap()).len(),
        31
    );
}

#[test]
fn unwritable_places_are_errors_naming_the_path() {
    // trajectory.xyz cannot be created (a directory is in the way): reported by `new`, before
    // the run.
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("trajectory.xyz")).unwrap();
    let cfg = config(&["output.xyz_every=5"]);
    let e = TrajectoryWriter::new(dir.path(), &cfg.output, &cfg.sim.sim_box).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("cannot write ")
            && msg.contains(&dir.path().join("trajectory.xyz").display().to_string()),
        "{msg}"
    );

    // vtk/ cannot be created (a file is in the way).
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("vtk"), "").unwrap();
    let cfg = config(&["output.vtk_every=5"]);
    let e = TrajectoryWriter::new(dir.path(), &cfg.output, &cfg.sim.sim_box).unwrap_err();
    assert!(
        e.to_string()
            .contains(&dir.path().join("vtk").display().to_string()),
        "{e}"
    );

    // The directory disappears during the run: the run stops with an error naming the frame.
    let dir = tempfile::tempdir().unwrap();
    let mut w = TrajectoryWriter::new(dir.path(), &cfg.output, &cfg.sim.sim_box).unwrap();
    std::fs::remove_dir_all(dir.path().join("vtk")).unwrap();
    std::fs::write(dir.path().join("vtk"), "").unwrap();
    let err = run_with_observer(&cfg, |_| {}, 1, &mut |_| {}, &mut |s, k, p| {
        w.maybe_write(s, k, p).map(|_| ())
    })
    .unwrap_err();
    assert!(matches!(err, RunError::Output(_)), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("frame_10.vtp"), "{msg}");
}
