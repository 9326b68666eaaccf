//! No heap allocation in a moving step after the first (issue #17): every pass keeps its buffers
//! in the simulation (the pair list and the cell sort of a rebuild, the density, force and grad-h
//! scratch, the spatial sort's order and bookkeeping, the wall factors), so a long run does not churn the
//! allocator, and a GPU or MPI pass can own its buffers the same way. Counted with a global
//! allocator that counts every `alloc` and `realloc` made on the threads of the simulation's
//! thread pool (not the test harness's, nor another test's set-up running meanwhile).
//!
//! The exception, by construction: a split/merge step that changes the particle set allocates
//! (the plan's records, and the particle arrays when the count passes their capacity). With more
//! than one thread, the first use of a per-thread buffer on a worker (which worker steals which
//! task is not deterministic) and rayon's own deques may allocate a few times; the strict count
//! is therefore on one thread, and two threads are held to a small bound.

use mesomix_config::{RunConfig, load_str, parse_overrides};
use mesomix_engine::sim::Simulation;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// Counts the allocations of the threads that opted in ([`COUNTED`]), and hands every call to
/// the system allocator.
struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

/// The pool whose threads count now (0: none).
static COUNTING_POOL: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// The pool this thread belongs to (0: not a simulation pool's thread); a const-initialised
    /// `Cell`, so reading it never allocates.
    static POOL: Cell<u64> = const { Cell::new(0) };
}

/// Count one allocation if this thread belongs to the pool being counted (the threads of an
/// earlier test's pool, still winding down, do not count).
fn note() {
    let pool = POOL.with(Cell::get);
    if pool != 0 && pool == COUNTING_POOL.load(Ordering::Relaxed) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every method forwards its arguments unchanged to `System`, which upholds the
// `GlobalAlloc` contract; the counter touches no memory that is handed out.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's `layout` obligations are passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` through this allocator with this `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: as for `dealloc`; `new_size` is the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// `examples/NAME` with the overrides.
fn example(name: &str, sets: &[&str]) -> RunConfig {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name);
    let text = std::fs::read_to_string(path).unwrap();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    load_str(&text, &parse_overrides(&sets).unwrap()).unwrap()
}

/// What `steps` steps after the first allocated: per step, with the step's split + merge count.
struct Steps {
    allocations: Vec<u64>,
    events: Vec<u64>,
    list_builds: u64,
}

/// The tests of this file share the counter: they run one at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn count(cfg: &RunConfig, steps: usize, threads: usize) -> Steps {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    static NEXT_POOL: AtomicU64 = AtomicU64::new(1);
    let id = NEXT_POOL.fetch_add(1, Ordering::Relaxed);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .start_handler(move |_| POOL.with(|c| c.set(id)))
        .build()
        .unwrap();
    COUNTING_POOL.store(id, Ordering::Relaxed);
    pool.install(|| {
        let mut sim = Simulation::new(cfg.sim.clone()).unwrap();
        sim.step().unwrap();
        let builds0 = sim.counters().list_builds;
        let mut out = Steps {
            allocations: Vec::with_capacity(steps),
            events: Vec::with_capacity(steps),
            list_builds: 0,
        };
        for _ in 0..steps {
            let c0 = sim.counters();
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            sim.step().unwrap();
            let after = ALLOCATIONS.load(Ordering::Relaxed);
            let c1 = sim.counters();
            out.allocations.push(after - before);
            out.events
                .push(c1.splits + c1.merges - c0.splits - c0.merges);
        }
        out.list_builds = sim.counters().list_builds - builds0;
        out
    })
}

/// The moving systems without interfaces: flow with solute (the reference fluid of Sec. IV),
/// walls with a moving wall (Couette) and a body force (Poiseuille); long enough for several list
/// rebuilds and spatial sorts (a small skin and `neighbour.sort_every` = 2 make them frequent).
#[test]
fn a_moving_step_allocates_nothing_after_the_first() {
    for name in ["flow_case2.toml", "couette.toml", "poiseuille.toml"] {
        let cfg = example(name, &["neighbour.sort_every=2", "neighbour.skin=0.3"]);
        let s = count(&cfg, 400, 1);
        assert!(
            s.list_builds >= 6,
            "{name}: only {} list builds (no sort tested)",
            s.list_builds
        );
        let total: u64 = s.allocations.iter().sum();
        let first = s.allocations.iter().position(|&a| a > 0);
        eprintln!(
            "{name}: {total} allocations in 400 steps, {} list builds",
            s.list_builds
        );
        assert_eq!(
            total, 0,
            "{name}: {total} allocations in 400 steps after the first ({} list builds), the first at step {first:?}",
            s.list_builds
        );
    }
}

/// The multiscale step (variable h, grad-h, split and merge): no allocation in a step that
/// changes no particle.
#[test]
fn a_multiscale_step_allocates_only_when_particles_split_or_merge() {
    let cfg = example(
        "multiscale_sec5.toml",
        &["neighbour.sort_every=2", "neighbour.skin=0.3"],
    );
    let s = count(&cfg, 300, 1);
    let quiet: Vec<u64> = s
        .allocations
        .iter()
        .zip(&s.events)
        .filter(|(_, e)| **e == 0)
        .map(|(a, _)| *a)
        .collect();
    assert!(
        quiet.len() >= 100,
        "only {} steps without events",
        quiet.len()
    );
    assert!(s.list_builds >= 6, "only {} list builds", s.list_builds);
    let total: u64 = quiet.iter().sum();
    eprintln!(
        "multiscale: {total} allocations in {} steps without events ({} with), {} list builds",
        quiet.len(),
        s.events.iter().filter(|&&e| e > 0).count(),
        s.list_builds
    );
    assert_eq!(
        total,
        0,
        "{total} allocations in the {} steps without split or merge",
        quiet.len()
    );
}

/// Two threads: the per-thread buffers and rayon's deques may allocate when a worker first takes
/// a kind of task, a handful of times in a run, never per step.
#[test]
fn two_threads_allocate_at_most_a_few_times_in_a_run() {
    let cfg = example(
        "flow_case2.toml",
        &["neighbour.sort_every=2", "neighbour.skin=0.3"],
    );
    let s = count(&cfg, 400, 2);
    let total: u64 = s.allocations.iter().sum();
    eprintln!("two threads: {total} allocations in 400 steps");
    assert!(
        total <= 16,
        "{total} allocations in 400 steps on two threads: {:?}",
        s.allocations
    );
}
