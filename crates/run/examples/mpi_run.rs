//! Under `mpirun -n R`: a configuration run decomposed over R MPI ranks gives every particle the
//! bits the one-process run gives it. Rank 0 gathers the owned particles of every rank, runs the
//! same configuration in one process, and compares the trajectory hashes and every field; it
//! prints the steps' wall time on both, the ghosts per rank and the bytes a step exchanges.
//! Exits 1 on a difference. `.ci/run` runs it for R = 2, 3, 4:
//!
//! ```text
//! cargo build --release -p mesomix-run --features mpi --example mpi_run
//! mpirun --oversubscribe -n 2 target/release/examples/mpi_run examples/flow_case2.toml 100 [--set KEY=VALUE]…
//! ```

use mesomix_engine::comm::Transport;
use mesomix_engine::domain::Decomposition;
use mesomix_engine::exchange::Decomposed;
use mesomix_engine::hash::trajectory_hash;
use mesomix_engine::particles::Particles;
use mesomix_engine::sim::Simulation;
use mesomix_run::mpi::MpiTransport;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

fn main() -> ExitCode {
    match run() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<bool, Box<dyn std::error::Error>> {
    let (_session, mpi) = MpiTransport::init()?;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (file, steps) = match args.as_slice() {
        [f, s, ..] => (f.clone(), s.parse::<u64>()?),
        _ => return Err("usage: mpi_run FILE STEPS [--set KEY=VALUE]…".into()),
    };
    let sets: Vec<String> = args[2..]
        .chunks(2)
        .filter(|c| c[0] == "--set" && c.len() == 2)
        .map(|c| c[1].clone())
        .collect();
    let overrides = mesomix_config::parse_overrides(&sets)?;
    let cfg = mesomix_config::load_file(std::path::Path::new(&file), &overrides)?;
    let spec = cfg.sim;
    let (me, ranks) = (mpi.rank(), mpi.ranks());
    let d = Decomposition::for_spec(&spec, ranks)?;
    let comm = Arc::new(Decomposed::new(Box::new(mpi.clone()), d));
    let mut sim = Simulation::new_decomposed(spec.clone(), comm.clone())?;
    let t0 = Instant::now();
    for _ in 0..steps {
        sim.step()?;
    }
    let secs = t0.elapsed().as_secs_f64();
    let ex = mpi.stats();
    let owned = sim.owned();
    let ghosts = sim.particles().len() - owned;
    // The owned particles of every rank to rank 0, with (owned, ghosts, seconds).
    let mut buf = Vec::new();
    sim.particles()
        .pack(&(0..owned).collect::<Vec<_>>(), &mut buf);
    let mut send = vec![Vec::new(); ranks];
    let mut head = Vec::new();
    for x in [
        owned as u64,
        ghosts as u64,
        secs.to_bits(),
        ex.exchanges,
        ex.bytes_sent,
        ex.seconds.to_bits(),
    ] {
        head.extend_from_slice(&x.to_le_bytes());
    }
    send[0] = [head, buf].concat();
    let mut recv = vec![Vec::new(); ranks];
    comm.transport().exchange(&mut send, &mut recv);
    if me != 0 {
        return Ok(true);
    }
    let mut all = Particles::new();
    let word = |b: &[u8], k: usize| u64::from_le_bytes(b[8 * k..8 * k + 8].try_into().unwrap());
    let mut rows = Vec::new();
    for (r, b) in recv.iter().enumerate() {
        let (o, g, s) = (
            word(b, 0) as usize,
            word(b, 1) as usize,
            f64::from_bits(word(b, 2)),
        );
        let (calls, bytes, xs) = (word(b, 3), word(b, 4), f64::from_bits(word(b, 5)));
        all.unpack(&b[48..], o)?;
        rows.push((r, o, g, s, calls, bytes, xs));
    }
    let t1 = Instant::now();
    let mut one = Simulation::new(spec)?;
    for _ in 0..steps {
        one.step()?;
    }
    let one_secs = t1.elapsed().as_secs_f64();
    let (want, got) = (trajectory_hash(one.particles()), trajectory_hash(&all));
    let by_tag = |ps: &Particles| {
        let mut b = Vec::new();
        ps.pack(&ps.indices_by_tag(), &mut b);
        b
    };
    let same = want == got && by_tag(&all) == by_tag(one.particles());
    let record = Particles::packed_size();
    println!(
        "mpi_run: {file}, {steps} steps, {} particles, {ranks} ranks (grid {:?}, ghost width {:.3})",
        all.len(),
        d.grid,
        d.ghost_width
    );
    for (r, o, g, s, calls, bytes, xs) in &rows {
        println!(
            "  rank {r}: {o} owned, {g} ghosts ({:.2} per owned), {s:.3} s for the steps, of which \
             {xs:.3} s ({:.1} %) in {calls} exchanges sending {:.1} B per owned particle per step",
            *g as f64 / *o as f64,
            100.0 * xs / s,
            *bytes as f64 / (*o as f64 * steps as f64)
        );
    }
    let ghosts: usize = rows.iter().map(|r| r.2).sum();
    println!(
        "  exchange: {record} B per ghost record; a step refreshes every ghost 2× (3× with the split solute step): \
         {:.0} B per owned particle per refresh",
        (ghosts * record) as f64 / all.len() as f64
    );
    println!(
        "  one process: {one_secs:.3} s; {ranks} ranks: {:.3} s (slowest rank); speed-up {:.2}",
        rows.iter().map(|r| r.3).fold(0.0, f64::max),
        one_secs / rows.iter().map(|r| r.3).fold(0.0, f64::max)
    );
    if same {
        println!("  trajectory_hash {got:016x} on both, every field of every particle equal");
    } else {
        eprintln!("mpi_run: MPI {got:016x}, one process {want:016x}: the runs differ");
    }
    Ok(same)
}
