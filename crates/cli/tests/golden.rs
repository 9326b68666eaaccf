//! Every trajectory stays the same, bit for bit, through refactoring (issue #17).
//!
//! The hashes below were recorded on main at 8d50fb7 (before the architecture work began) and
//! are the contract of every refactor: a change that moves one of them must say which sum it
//! reordered and why, and show the statistics unchanged (docs/validation.md), before the value
//! here is replaced.
//!
//! One change has replaced them since: every particle's sums in the order of its partners' tags
//! (`PairList::order_by_partner`, the groundwork of issue #18's rank-independent runs). It
//! reorders the per-particle sums of every moving run (the density, force, grad-h and solute
//! sums), so the moving examples and the `flow`/`flow+solute` bench hashes moved; the fixed ones
//! (`checkerboard`, `fixed_lattice`, `solute`) kept theirs, their lists being built in tag order
//! already. The 8d50fb7 values were: couette 6e8ca6435df0fde5, diffusion_walls bd53932cc1e77c46,
//! flow_case2 158a83e19ab48808, multiscale_sec5 0ea04f7137a9db95, multiscale_sec6
//! fd1b854fefdddf3e, poiseuille 3ae82c3c4c149df5; bench flow da10671519f6a48d / 659e2b026d81157d,
//! flow+solute f39a34d81941bb8b / e0bc3aee207b9c27 (N = 1000 / 8000). The validations before and
//! after are compared in docs/validation.md ("Sums in tag order"). They are not physics results: the physics is tested against theory in the
//! validations and the engine's tests; these only pin the floating-point trajectory.
//!
//! Each example runs shortened (20 + 60 steps, an event moved to t = 1, profile windows of 2 time
//! units), which keeps every pass it uses — walls, events, profiles, variable h with grad-h,
//! split and merge — in the trajectory. The `mesomix bench` hashes are the reference fluid's
//! (MODEL §10) at 150 steps, as quoted in issue #17.

mod common;
use common::{example, hash_of, mesomix};

/// (example file, trajectory_hash after 20 + 60 steps).
const EXAMPLES: [(&str, &str); 8] = [
    ("checkerboard.toml", "81e98ad70eca344f"),
    ("couette.toml", "d22af792fdc00240"),
    ("diffusion_walls.toml", "7f58eaaa31420551"),
    ("fixed_lattice.toml", "dd9ef031943fc6b5"),
    ("flow_case2.toml", "cb7dd630cdaae8a5"),
    ("multiscale_sec5.toml", "716a6a412e898aba"),
    ("multiscale_sec6.toml", "a6238119c4bafd5d"),
    ("poiseuille.toml", "7c11a7ab346d3353"),
];

#[test]
fn every_example_keeps_its_trajectory_hash() {
    let tmp = tempfile::tempdir().unwrap();
    let mut wrong = Vec::new();
    for (threads, (name, want)) in EXAMPLES.iter().enumerate().map(|(k, e)| (1 + k % 2, e)) {
        let file = example(name);
        let text = std::fs::read_to_string(&file).unwrap();
        let out = tmp.path().join(name);
        let mut cmd = mesomix();
        cmd.arg("run").arg(&file).arg("--out").arg(&out).args([
            "--quiet",
            "--threads",
            &threads.to_string(),
        ]);
        let mut sets = vec![
            "run.equilibration_steps=20",
            "run.steps=60",
            "run.sample_every=5",
        ];
        if text.contains("[[event]]") {
            sets.push("event.0.at_time=1.0");
        }
        if text.contains("[[profile]]") {
            sets.push("profile.0.window=2.0");
        }
        for s in sets {
            cmd.args(["--set", s]);
        }
        let o = cmd.output().unwrap();
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !err.contains("time-step limit"),
            "{name}: an example outside the time-step rules of thumb: {err}"
        );
        let got = hash_of(&out);
        if got != *want {
            wrong.push(format!(
                "{name} ({threads} threads): {got}, recorded {want}"
            ));
        }
    }
    assert!(
        wrong.is_empty(),
        "trajectories changed:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_reference_fluid_keeps_its_bench_hashes() {
    // (particles, case, hash) from `mesomix bench --n N --steps 150 --seconds 0 --warmup 0 --hash`.
    let want = [
        (1000, "flow", "792b98b9378164f9"),
        (1000, "flow+solute", "9ef9e45d5264519f"),
        (1000, "solute", "7fe33ae9cdff95d5"),
        (8000, "flow", "21161f22cfc51500"),
        (8000, "flow+solute", "dc7979513775633c"),
        (8000, "solute", "0ab956a7dbc37a31"),
    ];
    let o = mesomix()
        .args([
            "bench",
            "--n",
            "1000,8000",
            "--steps",
            "150",
            "--seconds",
            "0",
        ])
        .args(["--warmup", "0", "--threads", "2", "--hash"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    for (n, case, hash) in want {
        let row = table
            .lines()
            .find(|l| l.starts_with(&format!("| {case} | {n} |")))
            .unwrap_or_else(|| panic!("no row for {case} at N = {n} in\n{table}"));
        assert!(
            row.ends_with(&format!("hash {hash} |")),
            "{case} at N = {n}: recorded {hash}, got {row}"
        );
    }
}
