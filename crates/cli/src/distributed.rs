//! `mpirun -n R mesomix run FILE …` (feature `mpi`, issue #18): this process is one rank of a
//! decomposed run. Every rank loads the same configuration and makes the same decisions; rank 0
//! alone prints, writes the outputs and the checkpoints (from the particles of every rank,
//! gathered in tag order), so a run on R ranks writes what the run in one process writes.

use crate::run_command::{Ranks, RunArgs, SILENT, load, run_loaded};
use anyhow::Result;
use mesomix_engine::comm::Transport;
use mesomix_engine::domain::Decomposition;
use mesomix_engine::exchange::Decomposed;
use mesomix_run::mpi::MpiTransport;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;

/// `mesomix run` as one rank of an MPI job.
pub fn run(args: RunArgs) -> Result<ExitCode> {
    let (_session, transport) = MpiTransport::init()?;
    let (rank, ranks) = (transport.rank(), transport.ranks());
    if rank != 0 {
        SILENT.store(true, Ordering::SeqCst);
    }
    let Some(cfg) = load(&args.file, &args.set)? else {
        return Ok(ExitCode::from(2));
    };
    let decomposition = Decomposition::for_spec(&cfg.sim, ranks)?;
    log::info!(
        "rank {rank} of {ranks}: subdomain grid {:?}",
        decomposition.grid
    );
    let stats = transport.clone();
    let comm = Arc::new(Decomposed::new(Box::new(transport), decomposition));
    let exchanges = Box::new(move || {
        let s = stats.stats();
        format!(
            "{} exchanges, {:.1} MB sent, {:.2} s in them",
            s.exchanges,
            s.bytes_sent as f64 * 1e-6,
            s.seconds
        )
    });
    run_loaded(args, cfg, Some(Ranks { comm, exchanges }))
}
