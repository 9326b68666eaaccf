//! Under `mpirun -n R`: migration and ghost exchange over MPI give every rank the store (owned
//! particles, then ghosts, every field, bit for bit) that the same exchange over R thread ranks
//! in one process gives. Exits 1 on a difference. `.ci/run` runs it for R = 2, 3, 4:
//!
//! ```text
//! cargo build --release -p mesomix-run --features mpi --example mpi_exchange
//! mpirun --oversubscribe -n 3 target/release/examples/mpi_exchange
//! ```

use mesomix_engine::comm::{ThreadTransport, Transport};
use mesomix_engine::domain::Decomposition;
use mesomix_engine::exchange::GhostLayer;
use mesomix_engine::geometry::SimBox;
use mesomix_engine::particles::{Kind, NewParticle, Particles};
use mesomix_run::mpi::MpiTransport;
use std::hash::Hasher;
use std::process::ExitCode;

/// 3000 particles at pseudo-random places of the box (some beyond the bounded z, as walls are).
fn scattered(b: &SimBox) -> Particles {
    let mut rng = mesomix_engine::testing::Uniform::new(12345u64);
    let mut next = || rng.next_f64();
    let mut ps = Particles::new();
    for k in 0..3000 {
        let pos = b.wrap(std::array::from_fn(|a| {
            b.lengths[a] * (1.1 * next() - 0.05)
        }));
        ps.push(NewParticle {
            kind: if k % 9 == 0 { Kind::Wall } else { Kind::Fluid },
            pos,
            vel: [next(), next(), next()],
            mass: 1.0 + next(),
            phi: next(),
            h: 1.0,
            group: 0,
        });
    }
    ps
}

/// The exchange on one rank: start from every R-th particle, rebuild, change the owned φ,
/// refresh; the FNV-1a hash of the whole store, packed in storage order.
fn layout(t: &dyn Transport, d: &Decomposition, all: &Particles) -> u64 {
    let (me, n) = (t.rank(), t.ranks());
    let mine: Vec<usize> = (0..all.len()).filter(|i| i % n == me).collect();
    let mut buf = Vec::new();
    all.pack(&mine, &mut buf);
    let mut ps = Particles::new();
    ps.unpack(&buf, mine.len())
        .expect("packed by the same store");
    let mut layer = GhostLayer::new(&ps);
    layer.rebuild(d, t, &mut ps).expect("exchange");
    for i in 0..layer.owned() {
        ps.phi[i] = 0.5 * ps.phi[i] + ps.tag[i] as f64;
    }
    layer.refresh(t, &mut ps).expect("refresh");
    let mut bytes = Vec::new();
    ps.pack(&(0..ps.len()).collect::<Vec<_>>(), &mut bytes);
    let mut h = fnv::FnvHasher::default();
    h.write_usize(layer.owned());
    h.write(&bytes);
    h.finish()
}

fn main() -> ExitCode {
    let (_session, mpi) = match MpiTransport::init() {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let b = SimBox::new([12.0, 10.0, 14.0], [true, true, false]);
    let all = scattered(&b);
    let d = match Decomposition::choose(b, mpi.ranks(), 2.4, [true; 3]) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mine = layout(&mpi, &d, &all);
    // Every rank's hash to rank 0.
    let n = mpi.ranks();
    let mut send = vec![Vec::new(); n];
    send[0] = mine.to_le_bytes().to_vec();
    let mut recv = vec![Vec::new(); n];
    mpi.exchange(&mut send, &mut recv);
    if mpi.rank() != 0 {
        return ExitCode::SUCCESS;
    }
    let over_mpi: Vec<u64> = recv
        .iter()
        .map(|b| u64::from_le_bytes(b[..8].try_into().expect("8 bytes")))
        .collect();
    let over_threads: Vec<u64> = std::thread::scope(|s| {
        let hs: Vec<_> = ThreadTransport::group(n)
            .into_iter()
            .map(|t| {
                let (d, all) = (&d, &all);
                s.spawn(move || layout(&t, d, all))
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("no panic"))
            .collect()
    });
    if over_mpi == over_threads {
        println!(
            "mpi_exchange: {n} ranks (grid {:?}): every rank's store over MPI equals the thread ranks' ({:016x?})",
            d.grid, over_mpi
        );
        ExitCode::SUCCESS
    } else {
        eprintln!(
            "mpi_exchange: {n} ranks differ: MPI {over_mpi:016x?}, threads {over_threads:016x?}"
        );
        ExitCode::FAILURE
    }
}
