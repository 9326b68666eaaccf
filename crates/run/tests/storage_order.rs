//! A step does not depend on the order in which the particles are stored (issue #18's
//! precondition for runs that are the same on any number of ranks): every per-particle sum walks
//! the particle's pairs in the order of the partners' tags (`PairList::order_by_partner`), every
//! pair value depends on its pair alone and flips sign exactly with the pair's orientation, the
//! noise is keyed by tags, and split/merge decides in tag order. So a run whose initial particles
//! are stored in a random order — on another thread count — ends bit for bit where the run in
//! lattice order ends: the trajectory hash over (tag, r, v, φ) and every particle's ρ, h and a.
//! This can fail: before the incidence was ordered by tag the hashes differed for every example
//! (each sum followed the storage order).

use mesomix_config::{load_str, parse_overrides};
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::particles::Particles;
use mesomix_engine::sim::Simulation;

/// `examples/NAME` with the overrides.
fn example(name: &str, sets: &[&str]) -> mesomix_engine::spec::SimSpec {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name);
    let text = std::fs::read_to_string(path).unwrap();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    load_str(&text, &parse_overrides(&sets).unwrap())
        .unwrap()
        .sim
}

/// A pseudo-random permutation of 0..n (Fisher–Yates with a fixed LCG).
fn shuffled(n: usize, seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    let mut k = seed;
    for i in (1..n).rev() {
        k = k
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        order.swap(i, (k >> 33) as usize % (i + 1));
    }
    order
}

/// ρ, h and a of every particle in tag order, as bits.
fn per_particle_bits(ps: &Particles) -> Vec<(u64, u64, [u64; 3])> {
    ps.indices_by_tag()
        .into_iter()
        .map(|i| {
            (
                ps.rho[i].to_bits(),
                ps.h[i].to_bits(),
                ps.acc[i].map(f64::to_bits),
            )
        })
        .collect()
}

/// Run `steps` steps of `name` on `threads` threads, the initial storage shuffled by `seed`
/// (`None`: lattice order).
fn run(name: &str, sets: &[&str], steps: usize, threads: usize, seed: Option<u64>) -> Simulation {
    let spec = example(name, sets);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = Simulation::new_with(spec, |ps| {
            if let Some(seed) = seed {
                ps.permute(&shuffled(ps.len(), seed));
            }
        })
        .unwrap();
        for _ in 0..steps {
            sim.step().unwrap();
        }
        sim
    })
}

fn check(name: &str, sets: &[&str], steps: usize) {
    let plain = run(name, sets, steps, 1, None);
    for (threads, seed) in [(1, 11), (2, 29)] {
        let shuffled = run(name, sets, steps, threads, Some(seed));
        assert!(
            plain.particles().tag != shuffled.particles().tag,
            "{name}: the storage orders should differ"
        );
        assert_eq!(
            format!("{:016x}", trajectory_hash(shuffled.particles())),
            format!("{:016x}", trajectory_hash(plain.particles())),
            "{name}: shuffled storage (seed {seed}, {threads} threads)"
        );
        assert!(
            per_particle_bits(shuffled.particles()) == per_particle_bits(plain.particles()),
            "{name}: ρ, h or a differ with shuffled storage (seed {seed})"
        );
    }
}

#[test]
fn fixed_particles_do_not_depend_on_the_storage_order() {
    check("fixed_lattice.toml", &[], 40);
}

#[test]
fn moving_particles_do_not_depend_on_the_storage_order() {
    // A small skin for many rebuilds; no spatial sort (it would put both runs in the same
    // storage order at the first build, which hides the question).
    check(
        "flow_case2.toml",
        &["neighbour.skin=0.3", "neighbour.sort_every=0"],
        150,
    );
}

#[test]
fn walls_do_not_depend_on_the_storage_order() {
    check("couette.toml", &["neighbour.sort_every=0"], 150);
}

#[test]
fn split_and_merge_do_not_depend_on_the_storage_order() {
    let sets = ["neighbour.sort_every=0"];
    let plain = run("multiscale_sec5.toml", &sets, 150, 1, None);
    let c = plain.counters();
    assert!(c.splits > 0 && c.merges > 0, "{c:?}");
    check("multiscale_sec5.toml", &sets, 150);
}
