//! `mesomix bench`: throughput of the reference systems of issue #6 (MODEL §10).
//!
//! Cases, each a periodic simple-cubic lattice (spacing 5, m = 100, φ = 0.5, h = 6, support 12,
//! cubic spline) filling a cube of `side³` particles:
//!
//! * `flow` — the reference fluid of MODEL §10 (Tait c = 5, η = 2, ζ = 0, T = 1, Δt = 0.01,
//!   thermal start), one Groot–Warren step per iteration, solute off;
//! * `flow+solute` — the same with the `generic`/`binomial` solute (harmonic mobility, split
//!   Euler–Maruyama step);
//! * `solute` — fixed particles (paper Sec. IV case 1), `generic`/`binomial`, Δt = 0.005: the
//!   solute pass alone.
//!
//! Each case runs on an explicit rayon pool of the given thread count after a few warm-up steps,
//! for at least the requested number of steps and of seconds. Peak memory is the process's
//! resident high-water mark (`VmHWM`), reset before each case through `/proc/self/clear_refs`
//! where the kernel allows it.

use anyhow::{Context, Result, bail};
use mesomix_engine::geometry::SimBox;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::sim::Simulation;
use mesomix_engine::spec::{
    BoundsPolicy, Entropy, Eos, EosKind, FluidParams, InitialVelocity, Integrator, LatticeSpec,
    Mobility, Motion, NeighbourParams, RunParams, Scheme, SimSpec, SoluteIntegrator, SoluteParams,
};
use std::time::Instant;

/// Lattice spacing of every case.
const SPACING: f64 = 5.0;

/// Which system a case runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Moving particles, solute off (MODEL §10).
    Flow,
    /// Moving particles with the generic/binomial solute.
    FlowSolute,
    /// Fixed particles, solute pass only.
    Solute,
}

impl Kind {
    /// Name used on the command line and in the table.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Flow => "flow",
            Kind::FlowSolute => "flow+solute",
            Kind::Solute => "solute",
        }
    }

    /// Parse a case name.
    pub fn parse(s: &str) -> Result<Self> {
        Ok(match s {
            "flow" => Kind::Flow,
            "flow+solute" | "flow-solute" => Kind::FlowSolute,
            "solute" => Kind::Solute,
            other => bail!("unknown bench case `{other}`; available: flow, flow+solute, solute"),
        })
    }
}

/// Command-line arguments of `mesomix bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Cases, comma-separated: flow, flow+solute, solute.
    #[arg(long, value_delimiter = ',', default_value = "flow,flow+solute,solute")]
    cases: Vec<String>,
    /// Particles, comma-separated: each rounded to a cube side³ (e.g. 1000, 8000, 1000000).
    #[arg(long, value_delimiter = ',', default_value = "1000,8000")]
    n: Vec<usize>,
    /// Thread counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Minimum timed steps per case.
    #[arg(long, default_value_t = 20)]
    steps: u64,
    /// Minimum timed seconds per case.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Untimed warm-up steps per case.
    #[arg(long, default_value_t = 5)]
    warmup: u64,
    /// Verlet skin of the moving cases (default: the engine's `neighbour.skin` default).
    #[arg(long)]
    skin: Option<f64>,
    /// Also print the trajectory hash after the timed steps (bit-identity across thread counts).
    /// Use with `--seconds 0` so that every case runs exactly `--steps` steps.
    #[arg(long)]
    hash: bool,
}

/// Entry point of the subcommand: parse the arguments, run and print the table.
pub fn main(args: BenchArgs) -> Result<()> {
    let kinds = args
        .cases
        .iter()
        .map(|c| Kind::parse(c))
        .collect::<Result<Vec<_>>>()?;
    let sides = args
        .n
        .iter()
        .map(|&n| ((n as f64).cbrt().round() as usize).max(3))
        .collect();
    if args.threads.contains(&0) {
        bail!("--threads: thread counts must be at least 1");
    }
    let o = Options {
        kinds,
        sides,
        threads: args.threads,
        steps: args.steps,
        seconds: args.seconds,
        warmup: args.warmup,
        hash: args.hash,
        skin: args.skin,
    };
    run(&o)?;
    Ok(())
}

/// Options of `mesomix bench`.
#[derive(Debug, Clone)]
pub struct Options {
    /// Cases to run.
    pub kinds: Vec<Kind>,
    /// Lattice cells per side (N = side³).
    pub sides: Vec<usize>,
    /// Thread counts.
    pub threads: Vec<usize>,
    /// Minimum number of timed steps per case.
    pub steps: u64,
    /// Minimum timed seconds per case.
    pub seconds: f64,
    /// Untimed steps before timing.
    pub warmup: u64,
    /// Record the trajectory hash at the end of each case.
    pub hash: bool,
    /// Verlet skin (`None`: the default).
    pub skin: Option<f64>,
}

/// One measured case.
#[derive(Debug, Clone)]
pub struct Row {
    /// Case.
    pub kind: Kind,
    /// Particles.
    pub particles: usize,
    /// Pairs in the list per particle (full neighbour count: 2 × pairs / N, skin included).
    pub neighbours: f64,
    /// Threads.
    pub threads: usize,
    /// Timed steps.
    pub steps: u64,
    /// Steps per second.
    pub steps_per_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_s: f64,
    /// Pair evaluations per second (listed pairs × steps/s).
    pub pairs_per_s: f64,
    /// Peak resident memory during the case, bytes (`None` if unavailable).
    pub peak_bytes: Option<u64>,
    /// Trajectory hash after the timed steps (with `--hash`).
    pub hash: Option<u64>,
    /// Timed steps per neighbour-list build (`None`: no build while timing).
    pub steps_per_build: Option<f64>,
}

/// The simulation specification of a case.
pub fn spec(kind: Kind, side: usize) -> SimSpec {
    let length = side as f64 * SPACING;
    let moving = kind != Kind::Solute;
    SimSpec {
        sim_box: SimBox::new([length; 3], [true; 3]),
        kernel: KernelKind::CubicSpline,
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
        solute: (kind != Kind::Flow).then_some(SoluteParams {
            scheme: Scheme::Generic,
            entropy: Entropy::Binomial,
            mobility: Mobility::Harmonic,
            diffusivity: 1.0,
            molecule_mass: 1.0,
            bounds: BoundsPolicy::Substep { max_depth: 12 },
            antithetic: false,
        }),
        lattices: vec![LatticeSpec {
            lo: [0.0; 3],
            hi: [length; 3],
            cells: [side; 3],
            mass: 100.0,
            phi: 0.5,
            velocity: if moving {
                InitialVelocity::Thermal
            } else {
                InitialVelocity::Zero
            },
            smoothing_length: 6.0,
            alternate_mass: None,
            arrangement: Default::default(),
            wall: None,
        }],
        run: RunParams {
            motion: if moving {
                Motion::Moving
            } else {
                Motion::Fixed
            },
            dt: if moving { 0.01 } else { 0.005 },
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

/// Reset the resident high-water mark (Linux `clear_refs` value 5); false if not possible.
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The resident high-water mark `VmHWM` in bytes.
fn peak_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Run one case.
pub fn run_case(kind: Kind, side: usize, threads: usize, o: &Options) -> Result<Row> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    let reset = reset_peak();
    pool.install(|| {
        let mut spec = spec(kind, side);
        if let Some(skin) = o.skin {
            spec.neighbour.skin = skin;
        }
        let mut sim = Simulation::new(spec).context("bench set-up")?;
        for _ in 0..o.warmup {
            sim.step().context("bench warm-up step")?;
        }
        let builds0 = sim.counters().list_builds;
        let t0 = Instant::now();
        let mut steps = 0u64;
        let mut pair_sum = 0usize;
        while steps < o.steps || t0.elapsed().as_secs_f64() < o.seconds {
            sim.step().context("bench step")?;
            pair_sum += sim.pairs().len();
            steps += 1;
        }
        let secs = t0.elapsed().as_secs_f64();
        let n = sim.particles().len();
        let steps_per_s = steps as f64 / secs;
        let pairs = pair_sum as f64 / steps as f64;
        Ok(Row {
            kind,
            particles: n,
            neighbours: 2.0 * pairs / n as f64,
            threads,
            steps,
            steps_per_s,
            particle_steps_per_s: steps_per_s * n as f64,
            pairs_per_s: steps_per_s * pairs,
            peak_bytes: if reset { peak_bytes() } else { None },
            hash: o.hash.then(|| trajectory_hash(sim.particles())),
            steps_per_build: Some(sim.counters().list_builds - builds0)
                .filter(|&b| b > 0)
                .map(|b| steps as f64 / b as f64),
        })
    })
}

/// The markdown table header.
pub const HEADER: &str = "| case | particles | neighbours/particle | threads | steps | steps/build | steps/s | particle-steps/s | pair evaluations/s | peak memory (MiB) |\n|---|---|---|---|---|---|---|---|---|---|";

/// One markdown table row.
pub fn format_row(r: &Row) -> String {
    let mem = r.peak_bytes.map_or_else(
        || "n/a".to_owned(),
        |b| format!("{:.0}", b as f64 / 1048576.0),
    );
    let hash = r
        .hash
        .map_or_else(String::new, |h| format!(" hash {h:016x} |"));
    let per_build = r
        .steps_per_build
        .map_or_else(|| "–".to_owned(), |s| format!("{s:.0}"));
    format!(
        "| {} | {} | {:.1} | {} | {} | {per_build} | {:.3e} | {:.3e} | {:.3e} | {mem} |{hash}",
        r.kind.name(),
        r.particles,
        r.neighbours,
        r.threads,
        r.steps,
        r.steps_per_s,
        r.particle_steps_per_s,
        r.pairs_per_s
    )
}

/// Run every case of `o`, printing the table as it goes.
pub fn run(o: &Options) -> Result<Vec<Row>> {
    println!("{HEADER}");
    let mut rows = Vec::new();
    for &kind in &o.kinds {
        for &side in &o.sides {
            for &threads in &o.threads {
                let row = run_case(kind, side, threads, o)?;
                println!("{}", format_row(&row));
                rows.push(row);
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The memory estimate's pair count (`mesomix_engine::memory::footprint`) stays above the list
    /// of the reference fluid from its lattice start through its melting (300 steps), and within
    /// 25 % of it (an estimate far above would refuse runs that fit).
    #[test]
    fn the_memory_estimate_holds_the_reference_fluids_pairs() {
        let spec = spec(Kind::Flow, 10);
        let estimate = mesomix_engine::memory::footprint(&spec).pairs as f64;
        let mut sim = Simulation::new(spec).unwrap();
        let mut most = sim.pairs().len();
        for _ in 0..300 {
            sim.step().unwrap();
            most = most.max(sim.pairs().len());
        }
        let most = most as f64;
        assert!(
            most <= estimate,
            "{most} pairs listed, {estimate} estimated"
        );
        assert!(
            estimate <= 1.25 * most,
            "{estimate} estimated for {most} pairs"
        );
    }
}
