//! Migration and ghost exchange of a decomposed run (issue #18), over any [`Transport`].
//!
//! A rank's store holds its owned particles first, then its ghosts: copies of the particles of
//! other ranks within the ghost width of its subdomain ([`crate::domain`]), in the order of their
//! source rank and, within one source, of that rank's send list. At a list build
//! ([`GhostLayer::rebuild`]) the ghosts are dropped, the owned particles that have left the
//! subdomain move to their new owner (whole store records, [`Particles::pack`]), and the ghost
//! lists are made afresh; between builds [`GhostLayer::refresh`] sends the same particles again
//! into the same ghost slots, so the pair list built over owned + ghosts stays valid.
//!
//! Everything here is decided by positions and the decomposition alone, and every buffer is
//! read in rank order, so the layout of each rank is the same for every transport and thread
//! count. Which storage slot a particle lands in does not change a trajectory: each particle's
//! sums run in its partners' tag order (`PairList::order_by_partner`).

use crate::comm::{Comm, Halo, Transport};
use crate::domain::Decomposition;
use crate::particles::{PackError, Particles};

/// A buffer that did not unpack into particles.
#[derive(Debug, thiserror::Error)]
#[error("rank {rank}: the particles from rank {from} did not unpack: {source}")]
pub struct ExchangeError {
    /// The receiving rank.
    pub rank: usize,
    /// The sending rank.
    pub from: usize,
    /// What was wrong with the buffer.
    #[source]
    pub source: PackError,
}

/// Which of a rank's particles are owned, and who ghosts what: the send lists of the last
/// rebuild, and the buffers of the exchanges (kept between steps, so a refresh allocates nothing
/// once they have grown).
#[derive(Debug, Default)]
pub struct GhostLayer {
    owned: usize,
    /// For each rank, the indices of owned particles it holds as ghosts (send order).
    sends: Vec<Vec<usize>>,
    /// Ghosts received from each rank at the last rebuild.
    received: Vec<usize>,
    send_buf: Vec<Vec<u8>>,
    recv_buf: Vec<Vec<u8>>,
    scratch: Vec<usize>,
}

impl GhostLayer {
    /// A layer for a store whose particles are all owned (before the first rebuild).
    pub fn new(particles: &Particles) -> Self {
        Self {
            owned: particles.len(),
            ..Self::default()
        }
    }

    /// The number of owned particles (stored first).
    pub fn owned(&self) -> usize {
        self.owned
    }

    /// Ghosts received from each rank at the last rebuild, in rank order.
    pub fn received(&self) -> &[usize] {
        &self.received
    }

    /// Drop the ghosts, move every owned particle outside this rank's subdomain to its owner,
    /// take in those that arrive (appended after the staying ones, in rank order), then send
    /// copies of the owned particles within the ghost width of other subdomains there and append
    /// the copies that arrive as ghosts. Collective: every rank calls it at the same step.
    pub fn rebuild(
        &mut self,
        d: &Decomposition,
        t: &dyn Transport,
        ps: &mut Particles,
    ) -> Result<(), ExchangeError> {
        let (me, n) = (t.rank(), t.ranks());
        self.sends.resize_with(n, Vec::new);
        self.send_buf.resize_with(n, Vec::new);
        self.recv_buf.resize_with(n, Vec::new);
        ps.truncate(self.owned);
        // Migration.
        for s in &mut self.sends {
            s.clear();
        }
        let mut keep = vec![true; ps.len()];
        for (i, k) in keep.iter_mut().enumerate() {
            let owner = d.owner(ps.pos[i]);
            if owner != me {
                self.sends[owner].push(i);
                *k = false;
            }
        }
        self.send_all(t, ps);
        ps.retain_mask(&keep);
        self.receive_all(t, ps)?;
        self.owned = ps.len();
        // Ghosts.
        for s in &mut self.sends {
            s.clear();
        }
        for i in 0..self.owned {
            d.ghost_ranks(ps.pos[i], me, &mut self.scratch);
            for &r in &self.scratch {
                self.sends[r].push(i);
            }
        }
        self.send_all(t, ps);
        self.received = self.receive_all(t, ps)?;
        Ok(())
    }

    /// Send the same owned particles as at the last rebuild again, into the same ghost slots
    /// (every field of the store: positions, velocities, φ, h, ρ, … as their owners have them
    /// now). Collective.
    pub fn refresh(&mut self, t: &dyn Transport, ps: &mut Particles) -> Result<(), ExchangeError> {
        ps.truncate(self.owned);
        self.send_all(t, ps);
        let got = self.receive_all(t, ps)?;
        debug_assert_eq!(
            got, self.received,
            "a refresh brings the ghosts of the rebuild"
        );
        Ok(())
    }

    /// [`GhostLayer::refresh`] of the store fields named in `fields` only, written over the
    /// ghosts' slots (the other fields of a ghost do not change between list builds). Collective.
    pub fn refresh_fields(
        &mut self,
        t: &dyn Transport,
        ps: &mut Particles,
        fields: &[&str],
    ) -> Result<(), ExchangeError> {
        for (buf, list) in self.send_buf.iter_mut().zip(&self.sends) {
            buf.clear();
            ps.pack_fields(fields, list, buf);
        }
        t.exchange(&mut self.send_buf, &mut self.recv_buf);
        let size = Particles::packed_size_of(fields);
        let mut at = self.owned;
        for (from, (buf, &count)) in self.recv_buf.iter().zip(&self.received).enumerate() {
            let fail = |source| ExchangeError {
                rank: t.rank(),
                from,
                source,
            };
            if buf.len() != count * size {
                return Err(fail(PackError::Length {
                    count,
                    want: count * size,
                    got: buf.len(),
                }));
            }
            ps.unpack_fields_into(fields, buf, at, count)
                .map_err(fail)?;
            at += count;
        }
        Ok(())
    }

    /// [`GhostLayer::refresh_fields`] of a per-particle array that is not a store field
    /// (`values`, indexed like the store): the ghosts' entries from their owners'. Collective.
    pub fn refresh_values(
        &mut self,
        t: &dyn Transport,
        values: &mut [f64],
    ) -> Result<(), ExchangeError> {
        for (buf, list) in self.send_buf.iter_mut().zip(&self.sends) {
            buf.clear();
            for &i in list {
                buf.extend_from_slice(&values[i].to_le_bytes());
            }
        }
        t.exchange(&mut self.send_buf, &mut self.recv_buf);
        let mut at = self.owned;
        for (from, (buf, &count)) in self.recv_buf.iter().zip(&self.received).enumerate() {
            if buf.len() != 8 * count || at + count > values.len() {
                return Err(ExchangeError {
                    rank: t.rank(),
                    from,
                    source: PackError::Length {
                        count,
                        want: 8 * count,
                        got: buf.len(),
                    },
                });
            }
            for (v, b) in values[at..at + count].iter_mut().zip(buf.chunks_exact(8)) {
                *v = f64::from_le_bytes(b.try_into().expect("eight bytes"));
            }
            at += count;
        }
        Ok(())
    }

    /// Pack `sends[r]` for every rank `r` and exchange the buffers.
    fn send_all(&mut self, t: &dyn Transport, ps: &Particles) {
        for (buf, list) in self.send_buf.iter_mut().zip(&self.sends) {
            buf.clear();
            ps.pack(list, buf);
        }
        t.exchange(&mut self.send_buf, &mut self.recv_buf);
    }

    /// Append the particles received from every rank, in rank order; their counts.
    fn receive_all(
        &mut self,
        t: &dyn Transport,
        ps: &mut Particles,
    ) -> Result<Vec<usize>, ExchangeError> {
        let size = Particles::packed_size();
        let mut counts = Vec::with_capacity(self.recv_buf.len());
        for (from, buf) in self.recv_buf.iter().enumerate() {
            let count = buf.len() / size;
            ps.unpack(buf, count).map_err(|source| ExchangeError {
                rank: t.rank(),
                from,
                source,
            })?;
            counts.push(count);
        }
        Ok(counts)
    }
}

/// The [`Comm`] of one rank of a decomposed run: its transport, the decomposition, and the ghost
/// layer the exchanges maintain. A list build sends whole store records; a halo exchange sends
/// the fields that can have changed since (r, v, φ, h, a, R after the drift; ρ, ν after the
/// densities; φ around the solute step).
#[derive(Debug)]
pub struct Decomposed {
    transport: Box<dyn Transport>,
    decomposition: Decomposition,
    layer: std::sync::Mutex<GhostLayer>,
}

impl Decomposed {
    /// The comm of the rank of `transport` in `decomposition` (which must have as many
    /// subdomains as the transport has ranks).
    pub fn new(transport: Box<dyn Transport>, decomposition: Decomposition) -> Self {
        assert_eq!(
            transport.ranks(),
            decomposition.ranks(),
            "one subdomain per rank"
        );
        Self {
            transport,
            decomposition,
            layer: std::sync::Mutex::new(GhostLayer::default()),
        }
    }

    /// The decomposition.
    pub fn decomposition(&self) -> &Decomposition {
        &self.decomposition
    }

    /// The transport.
    pub fn transport(&self) -> &dyn Transport {
        &*self.transport
    }

    fn layer(&self) -> std::sync::MutexGuard<'_, GhostLayer> {
        self.layer
            .lock()
            .expect("no pass panics holding the ghost layer")
    }
}

/// Records packed by this build's store fail to unpack only if the transport corrupted them.
const CORRUPT: &str = "the transport delivers the records it was given";

impl Comm for Decomposed {
    fn rank(&self) -> usize {
        self.transport.rank()
    }
    fn ranks(&self) -> usize {
        self.transport.ranks()
    }
    fn max(&self, x: f64) -> f64 {
        self.transport.max(x)
    }
    fn any(&self, x: bool) -> bool {
        self.transport.any(x)
    }
    fn halo(&self, halo: Halo, particles: &mut Particles) {
        // What changes on an owner between list builds, at each point of the step (a ghost's
        // tag, kind, mass and group do not).
        let fields: &[&str] = match halo {
            Halo::Drifted => &["pos", "vel", "phi", "h", "vel_pred", "phi_pred"],
            Halo::Densities => &["rho", "nu"],
            Halo::Solute => &["phi"],
        };
        self.layer()
            .refresh_fields(&*self.transport, particles, fields)
            .expect(CORRUPT);
    }
    fn halo_values(&self, values: &mut [f64]) {
        self.layer()
            .refresh_values(&*self.transport, values)
            .expect(CORRUPT);
    }
    fn ghost_width(&self) -> Option<f64> {
        Some(self.decomposition.ghost_width)
    }
    fn owns(&self, pos: [f64; 3]) -> bool {
        let b = self.decomposition.sim_box;
        self.decomposition.owner(b.wrap(pos)) == self.transport.rank()
    }
    fn start(&self, particles: &mut Particles) {
        let me = self.transport.rank();
        let keep: Vec<bool> = particles
            .pos
            .iter()
            .map(|&r| self.decomposition.owner(r) == me)
            .collect();
        particles.retain_mask(&keep);
        let mut layer = self.layer();
        *layer = GhostLayer::new(particles);
        layer
            .rebuild(&self.decomposition, &*self.transport, particles)
            .expect(CORRUPT);
    }
    fn replaced(&self, particles: &Particles) {
        let mut layer = self.layer();
        layer.owned = particles.len();
        for s in &mut layer.sends {
            s.clear();
        }
        layer.received.clear();
    }
    fn redistribute(&self, particles: &mut Particles) {
        self.layer()
            .rebuild(&self.decomposition, &*self.transport, particles)
            .expect(CORRUPT);
    }
    fn owned(&self) -> Option<usize> {
        Some(self.layer().owned())
    }
    fn min_u64(&self, x: u64) -> u64 {
        self.transport.gather_u64(x).into_iter().min().unwrap_or(x)
    }
    fn sum_u64(&self, x: u64) -> u64 {
        self.transport.gather_u64(x).into_iter().sum()
    }
    fn sum_tally(&self, tally: &mut crate::exact::Tally) {
        let mine = tally.to_bytes();
        let mut total = crate::exact::Tally {
            sums: vec![Default::default(); tally.sums.len()],
            counts: vec![0; tally.counts.len()],
        };
        for bytes in self.all_gather(mine) {
            total.merge(&tally.from_bytes_like(&bytes).expect(CORRUPT));
        }
        *tally = total;
    }
    fn gather(&self, bytes: Vec<u8>) -> Option<Vec<Vec<u8>>> {
        let n = self.transport.ranks();
        let mut send = vec![Vec::new(); n];
        send[0] = bytes;
        let mut recv = vec![Vec::new(); n];
        self.transport.exchange(&mut send, &mut recv);
        (self.transport.rank() == 0).then_some(recv)
    }
    fn all_gather(&self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
        let n = self.transport.ranks();
        let mut send = vec![bytes; n];
        let mut recv = vec![Vec::new(); n];
        self.transport.exchange(&mut send, &mut recv);
        recv
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::ThreadTransport;
    use crate::geometry::SimBox;
    use crate::particles::{Kind, NewParticle};

    /// `n` particles at pseudo-random positions of `b` (walls below and above a bounded z).
    fn scattered(b: &SimBox, n: usize, seed: u64) -> Particles {
        let mut rng = crate::testing::Uniform::new(seed);
        let mut next = || rng.next_f64();
        let mut ps = Particles::new();
        for k in 0..n {
            let pos = std::array::from_fn(|a| b.lengths[a] * (1.2 * next() - 0.1));
            let pos = b.wrap(pos);
            ps.push(NewParticle {
                kind: if k % 7 == 0 { Kind::Wall } else { Kind::Fluid },
                pos,
                vel: [next(), next(), next()],
                mass: 1.0,
                phi: next(),
                h: 1.0,
                group: 0,
            });
        }
        ps
    }

    /// Run `rounds` of (rebuild, change every owned φ, refresh) on `ranks` thread ranks, each
    /// starting from the particles with `index % ranks == rank` (anywhere in the box).
    fn decomposed(b: SimBox, all: &Particles, ranks: usize, w: f64) -> Vec<(Particles, usize)> {
        let d = Decomposition::choose(b, ranks, w, [true; 3]).unwrap();
        std::thread::scope(|s| {
            let hs: Vec<_> = ThreadTransport::group(ranks)
                .into_iter()
                .map(|t| {
                    let d = &d;
                    s.spawn(move || {
                        let me = t.rank();
                        let mine: Vec<usize> = (0..all.len()).filter(|i| i % ranks == me).collect();
                        let mut buf = Vec::new();
                        all.pack(&mine, &mut buf);
                        let mut ps = Particles::new();
                        ps.unpack(&buf, mine.len()).unwrap();
                        let mut layer = GhostLayer::new(&ps);
                        layer.rebuild(d, &t, &mut ps).unwrap();
                        for i in 0..layer.owned() {
                            ps.phi[i] = ps.tag[i] as f64 + 0.5;
                        }
                        layer.refresh(&t, &mut ps).unwrap();
                        (ps, layer.owned())
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        })
    }

    /// Over thread ranks that each hold every R-th particle, the masses met first are ordered
    /// by their smallest tag as in one process, and a tally sums to the one-process bits.
    #[test]
    fn first_masses_and_tallies_over_ranks_are_the_one_process_ones() {
        let b = SimBox::new([9.0, 8.0, 12.0], [true, true, false]);
        let mut all = scattered(&b, 300, 5);
        // Masses whose first tags differ from rank to rank; one mass is known already.
        for i in 0..all.len() {
            all.mass[i] = [3.0, 1.0, 7.0, 1.0, 2.5, 9.0][(i * 7 + i / 50) % 6];
        }
        let known = [2.5];
        let one = crate::comm::SingleProcess;
        let want = crate::stats::new_masses(&all, all.len(), &known, &one);
        let total = |ps: &Particles, n: usize| {
            let mut t = crate::exact::Tally::new();
            t.open_sums(1);
            t.open_counts(1);
            for i in 0..n {
                t.sums[0].add(ps.mass[i] * ps.phi[i]);
                t.counts[0] += 1;
            }
            t
        };
        let want_tally = total(&all, all.len());
        for ranks in 1..=4 {
            let d = Decomposition::choose(b, ranks, 2.2, [true; 3]).unwrap();
            std::thread::scope(|s| {
                let hs: Vec<_> = ThreadTransport::group(ranks)
                    .into_iter()
                    .map(|t| {
                        let (all, known) = (&all, &known);
                        s.spawn(move || {
                            let me = t.rank();
                            let mine: Vec<usize> =
                                (0..all.len()).filter(|i| i % ranks == me).collect();
                            let mut buf = Vec::new();
                            all.pack(&mine, &mut buf);
                            let mut ps = Particles::new();
                            ps.unpack(&buf, mine.len()).unwrap();
                            let comm = Decomposed::new(Box::new(t), d);
                            let masses = crate::stats::new_masses(&ps, ps.len(), known, &comm);
                            let mut tally = total(&ps, ps.len());
                            crate::comm::Comm::sum_tally(&comm, &mut tally);
                            (masses, tally)
                        })
                    })
                    .collect();
                for h in hs {
                    let (masses, tally) = h.join().unwrap();
                    assert_eq!(masses, want, "{ranks} ranks");
                    assert_eq!(tally, want_tally, "{ranks} ranks");
                }
            });
        }
        // Tags 1, 2, 5 and 6 are the first fluid particles of masses 1, 7, 9 and 3 (tag 0 is a
        // wall, tag 4 of the known mass).
        assert_eq!(want, [1.0, 7.0, 9.0, 3.0]);
    }

    #[test]
    fn every_particle_has_one_owner_and_every_partner_is_present() {
        let b = SimBox::new([9.0, 8.0, 12.0], [true, true, false]);
        let all = scattered(&b, 1500, 3);
        let w = 2.2;
        for ranks in 1..=4 {
            let d = Decomposition::choose(b, ranks, w, [true; 3]).unwrap();
            let out = decomposed(b, &all, ranks, w);
            let mut owners = vec![usize::MAX; all.len()];
            for (r, (ps, owned)) in out.iter().enumerate() {
                for i in 0..*owned {
                    let t = ps.tag[i] as usize;
                    assert_eq!(owners[t], usize::MAX, "tag {t} owned twice");
                    owners[t] = r;
                    assert_eq!(d.owner(ps.pos[i]), r);
                    assert_eq!(
                        ps.vel[i], all.vel[t],
                        "a migrated particle keeps its fields"
                    );
                }
                // Ghosts: exactly the particles of other ranks within reach, refreshed.
                let ghosts: std::collections::BTreeSet<u64> =
                    ps.tag[*owned..].iter().copied().collect();
                assert_eq!(ghosts.len(), ps.len() - owned, "no ghost twice");
                for i in *owned..ps.len() {
                    assert_eq!(ps.phi[i], ps.tag[i] as f64 + 0.5, "ghost refreshed");
                }
                let want: std::collections::BTreeSet<u64> = (0..all.len())
                    .filter(|&j| d.owner(all.pos[j]) != r && d.distance(all.pos[j], r) < w)
                    .map(|j| all.tag[j])
                    .collect();
                assert_eq!(ghosts, want, "{ranks} ranks, rank {r}");
                // Every particle within w of an owned one (periodic distance) is held here.
                let held: std::collections::BTreeSet<u64> = ps.tag.iter().copied().collect();
                for i in 0..*owned {
                    for j in 0..all.len() {
                        let dr = b.min_image(ps.pos[i], all.pos[j]);
                        if dr.iter().map(|x| x * x).sum::<f64>().sqrt() < w {
                            assert!(held.contains(&all.tag[j]), "partner {j} of {i} missing");
                        }
                    }
                }
            }
            assert!(
                owners.iter().all(|&o| o != usize::MAX),
                "a particle was lost"
            );
        }
    }
}
