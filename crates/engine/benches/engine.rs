//! Criterion benchmarks of the engine's hot passes.
//!
//! Measured, for N = 1000 (10³ simple-cubic lattice, box 50³) and N = 8000 (20³, box 100³), both
//! with spacing 5, mass 100, φ = 0.5, smoothing length h = 6 (support 2h = 12), cubic-spline kernel,
//! fully periodic, each on an explicit rayon pool of 1 and of 2 threads:
//!
//! * `neighbour_build` — `neighbour::build_pairs` (cell list → half pair list + incidence);
//!   throughput in pairs/s.
//! * `density_pass` — `density::compute_densities` on that pair list; throughput in pair
//!   evaluations/s.
//! * `solute_pass` — one `Simulation::step` for fixed particles (pair noise, fluxes, reduction,
//!   Euler–Maruyama with Brownian-bridge refinement), dt = 0.005, harmonic mobility, for the
//!   `generic_binomial` and `paper_stirling` models. Each configuration is reported twice: with
//!   throughput in pairs per step (`…/pairs/…`, pair updates/s) and in particles per step
//!   (`…/particles/…`, particle-steps/s).
//!
//! Benchmark ids read `<variant>/N<particles>/t<threads>`; criterion prints the `thrpt` line in
//! elements/s. Run with
//!
//! ```text
//! cargo bench -p mesomix-engine                    # everything (a few minutes on 2 cores)
//! cargo bench -p mesomix-engine -- solute_pass     # one group
//! ```

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use mesomix_engine::density::compute_densities;
use mesomix_engine::geometry::SimBox;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::neighbour::{PairList, build_pairs};
use mesomix_engine::particles::Particles;
use mesomix_engine::setup::particles_from_lattices;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::{
    BoundsPolicy, Entropy, Eos, EosKind, FluidParams, InitialVelocity, Integrator, LatticeSpec,
    Mobility, Motion, NeighbourParams, RunParams, Scheme, SimSpec, SoluteIntegrator, SoluteParams,
};
use std::hint::black_box;
use std::time::Duration;

/// Lattice spacing of every case.
const SPACING: f64 = 5.0;
/// Particle mass of every case.
const MASS: f64 = 100.0;
/// Smoothing length of every case (kernel support 2h = 12).
const H: f64 = 6.0;
/// Kernel of every case.
const KERNEL: KernelKind = KernelKind::CubicSpline;
/// Time step of the solute benchmarks.
const DT: f64 = 0.005;
/// Thread counts benchmarked.
const THREADS: [usize; 2] = [1, 2];
/// Lattice cells per side of the benchmarked systems (N = side³).
const SIDES: [usize; 2] = [10, 20];

/// One benchmarked system size: a `side³` lattice filling a periodic cube.
#[derive(Debug, Clone, Copy)]
struct Case {
    /// Lattice cells per side.
    side: usize,
}

impl Case {
    /// Number of particles.
    fn n(self) -> usize {
        self.side.pow(3)
    }

    /// Edge length of the periodic box.
    fn length(self) -> f64 {
        self.side as f64 * SPACING
    }

    /// The periodic simulation box.
    fn sim_box(self) -> SimBox {
        SimBox::new([self.length(); 3], [true; 3])
    }

    /// The lattice filling the box.
    fn lattice(self) -> LatticeSpec {
        LatticeSpec {
            lo: [0.0; 3],
            hi: [self.length(); 3],
            cells: [self.side; 3],
            mass: MASS,
            phi: 0.5,
            velocity: InitialVelocity::Zero,
            smoothing_length: H,
            alternate_mass: None,
            arrangement: Default::default(),
            wall: None,
        }
    }

    /// A fixed-particle simulation specification with the given solute model.
    fn spec(self, scheme: Scheme, entropy: Entropy) -> SimSpec {
        SimSpec {
            sim_box: self.sim_box(),
            kernel: KERNEL,
            fluid: FluidParams {
                temperature: 1.0,
                molecule_mass: 1.0,
                diffusivity: 1.0,
                shear_viscosity: 2.0,
                bulk_viscosity: 0.0,
                eos: Eos {
                    kind: EosKind::Tait,
                    background_pressure: 0.0,
                    ..Eos::default()
                },
                body_force: [0.0; 3],
            },
            solute: Some(SoluteParams {
                scheme,
                entropy,
                mobility: Mobility::Harmonic,
                diffusivity: 1.0,
                molecule_mass: 1.0,
                bounds: BoundsPolicy::Substep { max_depth: 12 },
                antithetic: false,
            }),
            lattices: vec![self.lattice()],
            run: RunParams {
                motion: Motion::Fixed,
                dt: DT,
                seed: 7,
                integrator: Integrator::default(),
                solute_integrator: SoluteIntegrator::default(),
            },
            neighbour: NeighbourParams::default(),
            walls: Default::default(),
            smoothing: Default::default(),
            interfaces: Vec::new(),
        }
    }

    /// Particles on the lattice, their cutoffs (2h) and the half pair list.
    fn system(self) -> (Particles, Vec<f64>, PairList) {
        let particles = particles_from_lattices(&[self.lattice()], 1.0, 7);
        let cutoff: Vec<f64> = particles.h.iter().map(|&h| KERNEL.support(h)).collect();
        let pairs = build_pairs(&particles.pos, &cutoff, &self.sim_box()).expect("pair list");
        (particles, cutoff, pairs)
    }
}

/// All benchmarked system sizes.
fn cases() -> impl Iterator<Item = Case> {
    SIDES.into_iter().map(|side| Case { side })
}

/// A rayon pool with exactly `threads` worker threads.
fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("rayon thread pool")
}

/// Benchmark id `<variant>/N<particles>/t<threads>`.
fn id(variant: &str, case: Case, threads: usize) -> String {
    format!("{variant}/N{}/t{threads}", case.n())
}

/// Shared group settings: few samples and a short measurement, so the suite stays quick.
fn configure(group: &mut BenchmarkGroup<'_, WallTime>) {
    group
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
}

/// `neighbour_build`: cell-list construction of the half pair list; throughput = pairs.
fn neighbour_build(c: &mut Criterion) {
    let mut group = c.benchmark_group("neighbour_build");
    configure(&mut group);
    for case in cases() {
        let (particles, cutoff, pairs) = case.system();
        let sim_box = case.sim_box();
        group.throughput(Throughput::Elements(pairs.len() as u64));
        for threads in THREADS {
            let pool = pool(threads);
            group.bench_function(id("build_pairs", case, threads), |b| {
                pool.install(|| {
                    b.iter(|| {
                        build_pairs(black_box(&particles.pos), black_box(&cutoff), &sim_box)
                            .expect("pair list")
                    })
                })
            });
        }
    }
    group.finish();
}

/// `density_pass`: mass and number densities by kernel summation; throughput = pairs.
fn density_pass(c: &mut Criterion) {
    let mut group = c.benchmark_group("density_pass");
    configure(&mut group);
    for case in cases() {
        let (mut particles, _, pairs) = case.system();
        let sim_box = case.sim_box();
        group.throughput(Throughput::Elements(pairs.len() as u64));
        for threads in THREADS {
            let pool = pool(threads);
            group.bench_function(id("cubic_spline", case, threads), |b| {
                pool.install(|| {
                    b.iter(|| {
                        compute_densities(
                            black_box(&mut particles),
                            black_box(&pairs),
                            &sim_box,
                            KERNEL,
                        )
                    })
                })
            });
        }
    }
    group.finish();
}

/// `solute_pass`: one full fixed-particle solute step; throughput = pairs per step (pair
/// updates/s) and, as a separate id, particles per step (particle-steps/s).
fn solute_pass(c: &mut Criterion) {
    let mut group = c.benchmark_group("solute_pass");
    configure(&mut group);
    let models = [
        ("generic_binomial", Scheme::Generic, Entropy::Binomial),
        ("paper_stirling", Scheme::Paper, Entropy::Stirling),
    ];
    for (name, scheme, entropy) in models {
        for case in cases() {
            let mut sim = Simulation::new(case.spec(scheme, entropy)).expect("simulation set-up");
            let per_step = [
                ("pairs", sim.pairs().len()),
                ("particles", sim.particles().len()),
            ];
            for threads in THREADS {
                let pool = pool(threads);
                for (unit, elements) in per_step {
                    group.throughput(Throughput::Elements(elements as u64));
                    group.bench_function(id(&format!("{name}/{unit}"), case, threads), |b| {
                        pool.install(|| b.iter(|| sim.step().expect("solute step")))
                    });
                }
            }
        }
    }
    group.finish();
}

/// The reference fluid of MODEL §10 (Tait c = 5, η = 2, ζ = 0, T = 1, Δt = 0.01, thermal start),
/// one full Groot–Warren step of moving particles, solute off and on (generic/binomial);
/// throughput in particle-steps. Compare with LAMMPS `sdpd/taitwater/isothermal`: 2.0×10⁵
/// particle-steps/s per core on this machine.
fn flow_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("flow_step");
    configure(&mut group);
    for (name, solute) in [("solute_off", false), ("solute_generic", true)] {
        for case in cases() {
            let mut spec = case.spec(Scheme::Generic, Entropy::Binomial);
            spec.run.motion = Motion::Moving;
            spec.run.dt = 0.01;
            spec.lattices[0].velocity = InitialVelocity::Thermal;
            if !solute {
                spec.solute = None;
            }
            let mut sim = Simulation::new(spec).expect("simulation set-up");
            for threads in THREADS {
                let pool = pool(threads);
                group.throughput(Throughput::Elements(sim.particles().len() as u64));
                group.bench_function(id(name, case, threads), |b| {
                    pool.install(|| b.iter(|| sim.step().expect("flow step")))
                });
            }
        }
    }
    group.finish();
}

criterion_group!(
    benches,
    neighbour_build,
    density_pass,
    solute_pass,
    flow_step
);
criterion_main!(benches);
