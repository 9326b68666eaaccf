//! A decomposed run through the runner (issue #18): R ranks as threads of one process
//! (`ThreadTransport`), each a `Run` with `RunOptions::comm`, give on rank 0 the outcome of the
//! one-process run bit for bit — trajectory hash, φ statistics, thermo log, averages, profiles,
//! final sums, counters — and a checkpoint written on R ranks continues on R′ ranks (one process
//! included) into the uninterrupted run. `mpirun` runs the same code over MPI (`.ci/run`).

use mesomix_config::{RunConfig, load_file, parse_overrides};
use mesomix_engine::comm::ThreadTransport;
use mesomix_engine::domain::Decomposition;
use mesomix_engine::exchange::Decomposed;
use mesomix_run::checkpoint::{self, FILE_NAME};
use mesomix_run::profile::ProfileSpec;
use mesomix_run::runner::{CheckpointPlan, RunOptions, RunOutcome, run_session};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// `examples/<name>.toml` with the overrides and a profile along z.
fn example(name: &str, set: &[&str]) -> RunConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(format!("{name}.toml"));
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let mut cfg = load_file(&path, &parse_overrides(&set).unwrap())
        .unwrap_or_else(|e| panic!("{}", e.render(name, "")));
    cfg.output.profiles = vec![ProfileSpec {
        axis: 2,
        bins: 5,
        window: None,
    }];
    cfg
}

/// `cfg` on `ranks` thread ranks (`ranks = 0`: one process without a comm, one worker thread),
/// with two worker threads per rank on an even number of ranks and one on an odd number (so the
/// tests below see (R, T) = (2, 2), (3, 1), (4, 2)), checkpointing into `ckpt` at the end when
/// given and continuing from `restart` when given; rank 0's outcome.
fn run(cfg: &RunConfig, ranks: usize, ckpt: Option<&Path>, restart: Option<&Path>) -> RunOutcome {
    let threads = if ranks > 0 && ranks.is_multiple_of(2) {
        2
    } else {
        1
    };
    run_on(cfg, ranks, threads, ckpt, restart)
}

/// [`run`] with `threads` worker threads per rank.
fn run_on(
    cfg: &RunConfig,
    ranks: usize,
    threads: usize,
    ckpt: Option<&Path>,
    restart: Option<&Path>,
) -> RunOutcome {
    let opts = |comm| RunOptions {
        reports: 1,
        checkpoint: ckpt.map(|p| CheckpointPlan {
            path: p.to_owned(),
            every: 0,
        }),
        restart: restart.map(|p| checkpoint::read(p).unwrap()),
        comm,
        ..RunOptions::default()
    };
    let go = |comm| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            run_session(cfg, |_| {}, opts(comm), &mut |_| {}, &mut |_, _, _| Ok(())).unwrap()
        })
    };
    if ranks == 0 {
        return go(None);
    }
    let d = Decomposition::for_spec(&cfg.sim, ranks).unwrap();
    let mut outs: Vec<RunOutcome> = std::thread::scope(|s| {
        let hs: Vec<_> = ThreadTransport::group(ranks)
            .into_iter()
            .map(|t| {
                let go = &go;
                s.spawn(move || {
                    let comm: Arc<dyn mesomix_engine::comm::Comm> =
                        Arc::new(Decomposed::new(Box::new(t), d));
                    go(Some(comm))
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    outs.swap_remove(0)
}

/// Everything the outputs are made of, equal bit for bit (Debug text: f64 bits exactly, NaN
/// equal to itself).
fn same(a: &RunOutcome, b: &RunOutcome, what: &str) {
    assert_eq!(
        format!("{:016x}", a.trajectory_hash),
        format!("{:016x}", b.trajectory_hash),
        "{what}: trajectory"
    );
    let parts = |o: &RunOutcome| {
        [
            format!("{:?}", o.groups),
            format!("{:?}", o.thermo),
            format!("{:?}", o.averages),
            format!("{:?}", o.profiles),
            format!("{:?}", o.last),
            format!("{:?}", o.counters),
            format!(
                "{:?}",
                (
                    o.solute_initial,
                    o.mass_initial,
                    o.momentum_initial,
                    o.samples
                )
            ),
        ]
    };
    let names = [
        "φ statistics",
        "thermo log",
        "averages",
        "profiles",
        "final sums",
        "counters",
        "initial sums",
    ];
    for ((x, y), n) in parts(a).iter().zip(parts(b)).zip(names) {
        // (The final pair count sums each rank's list: a pair across two subdomains counts
        // on both, so it is compared apart.)
        if n == "final sums" {
            let cut = |s: &str| s[..s.find("pairs").unwrap_or(s.len())].to_owned();
            assert_eq!(cut(x), cut(&y), "{what}: {n}");
        } else {
            assert_eq!(x, &y, "{what}: {n}");
        }
    }
}

#[test]
fn moving_particles_give_the_one_process_outcome_on_one_to_four_ranks_and_threads() {
    // The Sec. IV case 2 fluid at Δt = 0.05: list builds, re-sorts and migration in the window.
    let cfg = example(
        "flow_case2",
        &["run.dt=0.05", "run.equilibration_steps=40", "run.steps=160"],
    );
    let one = run(&cfg, 0, None, None);
    assert!(one.counters.list_builds > 4, "{:?}", one.counters);
    for (ranks, threads) in (1..=4).flat_map(|r| [(r, 1), (r, 2)]) {
        let got = run_on(&cfg, ranks, threads, None, None);
        same(&got, &one, &format!("{ranks} ranks × {threads} threads"));
    }
}

#[test]
fn fixed_particles_give_the_one_process_outcome_on_three_ranks() {
    let cfg = example(
        "fixed_lattice",
        &["run.equilibration_steps=30", "run.steps=120"],
    );
    let one = run(&cfg, 0, None, None);
    same(&run(&cfg, 3, None, None), &one, "3 ranks");
}

#[test]
fn a_checkpoint_written_on_three_ranks_continues_on_two_and_on_one() {
    let with = |steps: u64| {
        example(
            "flow_case2",
            &[
                "run.dt=0.05",
                "run.equilibration_steps=40",
                &format!("run.steps={steps}"),
            ],
        )
    };
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join(FILE_NAME);
    let full = run(&with(200), 0, None, None);
    run(&with(90), 3, Some(&ckpt), None);
    for ranks in [2, 0] {
        let resumed = run(&with(200), ranks, None, Some(&ckpt));
        assert_eq!(resumed.restarted_from_step, Some(130));
        same(&resumed, &full, &format!("3 ranks → {ranks} ranks"));
    }
}

/// Walls (issue #18's acceptance): the Sec. VI channel between two wall lattices with the
/// upper wall's Dirichlet switch (an event) during the run, and the Couette flow's moving walls:
/// rank 0's outcome is the one-process one on 2–4 ranks — the wall guard's reflections, the
/// crossings counted over the ranks, and the solute through the walls (an exact sum) included.
#[test]
fn walls_with_a_dirichlet_switch_and_moving_walls_give_the_one_process_outcome() {
    for (name, set) in [
        (
            "diffusion_walls",
            &[
                "run.equilibration_steps=60",
                "run.steps=240",
                "event.0.at_time=4.0",
                "walls.guard=\"reflect\"",
            ][..],
        ),
        (
            "couette",
            &["run.equilibration_steps=40", "run.steps=160"][..],
        ),
        // Hot, without the repulsion: particles cross the wall planes and are reflected.
        (
            "diffusion_walls",
            &[
                "run.equilibration_steps=40",
                "run.steps=100",
                "event.0.at_time=4.0",
                "walls.repulsion_energy=0",
                "fluid.temperature=20",
            ][..],
        ),
    ] {
        let cfg = example(name, set);
        let one = run(&cfg, 0, None, None);
        if set.contains(&"walls.repulsion_energy=0") {
            assert!(one.wall_crossings > 0, "{name}: no crossing to reflect");
        }
        assert_eq!(one.events_fired.len(), cfg.plan.events.len(), "{name}");
        eprintln!(
            "{name}: {} list builds, {} wall crossings, solute through walls {:e}",
            one.counters.list_builds, one.wall_crossings, one.solute_through_walls
        );
        // The Dirichlet switch on every (R, T) ∈ {1, …, 4} × {1, 2}; the others on (2, 2),
        // (3, 1), (4, 2).
        let grid: Vec<(usize, usize)> = if name == "diffusion_walls" && set.len() == 4 {
            (1..=4).flat_map(|r| [(r, 1), (r, 2)]).collect()
        } else {
            vec![(2, 2), (3, 1), (4, 2)]
        };
        for (ranks, threads) in grid {
            let got = run_on(&cfg, ranks, threads, None, None);
            let ranks = format!("{ranks} ranks × {threads} threads");
            same(&got, &one, &format!("{name}, {ranks}"));
            assert_eq!(
                got.solute_through_walls.to_bits(),
                one.solute_through_walls.to_bits(),
                "{name}, {ranks}: solute through the walls"
            );
            assert_eq!(got.events_fired, one.events_fired);
        }
    }
}

/// The Sec. V multiscale box (variable h with grad-h, two interfaces, splits and merges from the
/// first steps on): rank 0's outcome is the one-process one on 2–4 ranks, with the splits and
/// merges of particles near subdomain boundaries decided as one process decides them.
#[test]
fn the_multiscale_box_with_splits_and_merges_gives_the_one_process_outcome() {
    let cfg = example(
        "multiscale_sec5",
        &["run.equilibration_steps=20", "run.steps=130"],
    );
    let one = run(&cfg, 0, None, None);
    let c = one.counters;
    eprintln!(
        "multiscale_sec5: {} splits, {} merges, {} waits, {} list builds",
        c.splits, c.merges, c.merge_waits, c.list_builds
    );
    assert!(c.splits > 0 && c.merges > 0, "{c:?}");
    let removed_at = removed_positions(&cfg);
    for ranks in 2..=4 {
        let d = Decomposition::for_spec(&cfg.sim, ranks).unwrap();
        let removed = removed_at.len();
        // Within the ghost width of another rank's subdomain: the event's members and
        // neighbours are on several ranks.
        let crossing = removed_at
            .iter()
            .filter(|&&r| {
                let me = d.owner(r);
                (0..ranks).any(|q| q != me && d.distance(r, q) < d.ghost_width)
            })
            .count();
        eprintln!(
            "{ranks} ranks: {crossing} of the {removed} particles removed by splits and merges \
             lay within the ghost width of another subdomain"
        );
        assert!(
            crossing > 0,
            "{ranks} ranks: no split or merge at a subdomain boundary"
        );
    }
    for (ranks, threads) in (1..=4).flat_map(|r| [(r, 1), (r, 2)]) {
        let got = run_on(&cfg, ranks, threads, None, None);
        same(&got, &one, &format!("{ranks} ranks × {threads} threads"));
    }
}

/// The positions (wrapped; those before the step) of the particles that splits and merges
/// removed over the one-process run of `cfg`: split parents and merge members.
fn removed_positions(cfg: &RunConfig) -> Vec<[f64; 3]> {
    let mut sim = mesomix_engine::sim::Simulation::new(cfg.sim.clone()).unwrap();
    let mut out = Vec::new();
    for _ in 0..cfg.plan.total_steps() {
        let before = sim.particles().clone();
        sim.step().unwrap();
        let now: std::collections::HashSet<u64> = sim.particles().tag.iter().copied().collect();
        out.extend(
            (0..before.len())
                .filter(|&i| !now.contains(&before.tag[i]))
                .map(|i| cfg.sim.sim_box.wrap(before.pos[i])),
        );
    }
    out
}
