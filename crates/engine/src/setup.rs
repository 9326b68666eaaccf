//! Initial conditions: particles from lattice specifications, thermal velocities.

use crate::noise::{Purpose, Stream, normals4};
use crate::particles::{Kind, NewParticle, Particles};
use crate::spec::{InitialVelocity, LatticeSpec};

/// Fill a particle store from cell-centred lattices, in input order, x fastest then y then z
/// (the sites of a cell, `Arrangement::basis`, innermost). Tags are assigned in that order,
/// starting at 0.
///
/// Lattices with `velocity = Thermal` get Maxwell velocities at `temperature`: each component
/// √(k_BT/m) ξ with ξ from the particle's own counter stream (seed, initial-velocity purpose,
/// tag), so they do not depend on storage order; then the centre-of-mass velocity of those
/// particles is removed so that their total momentum is zero.
pub fn particles_from_lattices(lattices: &[LatticeSpec], temperature: f64, seed: u64) -> Particles {
    particles_from_lattices_where(lattices, temperature, seed, |_| true)
}

/// One lattice site: its tag, kind, position, velocity before the centre-of-mass correction,
/// mass, and whether its velocity is thermal (and so corrected).
struct Site {
    tag: u64,
    particle: NewParticle,
    thermal: bool,
}

/// Every site of `lattices` in tag order (see [`particles_from_lattices`]), made one at a time.
fn sites(lattices: &[LatticeSpec], temperature: f64, seed: u64, mut each: impl FnMut(Site)) {
    let stream = Stream::new(seed, Purpose::InitialVelocity, 0);
    let mut tag = 0u64;
    for (group, lat) in lattices.iter().enumerate() {
        let a = lat.spacing();
        for iz in 0..lat.cells[2] {
            for iy in 0..lat.cells[1] {
                for ix in 0..lat.cells[0] {
                    for &b in lat.arrangement.basis() {
                        let c = [ix, iy, iz];
                        let mass = lat.mass_at(c);
                        let vel = match (lat.wall, lat.velocity) {
                            (Some(w), _) => w.velocity,
                            (None, InitialVelocity::Zero) => [0.0; 3],
                            (None, InitialVelocity::Thermal) => {
                                let xi = normals4(stream.particle_words(tag, 0));
                                let s = (temperature / mass).sqrt();
                                [s * xi[0], s * xi[1], s * xi[2]]
                            }
                        };
                        each(Site {
                            tag,
                            particle: NewParticle {
                                kind: if lat.wall.is_some() {
                                    Kind::Wall
                                } else {
                                    Kind::Fluid
                                },
                                pos: std::array::from_fn(|k| lat.lo[k] + (c[k] as f64 + b) * a[k]),
                                vel,
                                mass,
                                phi: lat.phi,
                                h: lat.smoothing_length,
                                group: group as u32,
                            },
                            thermal: lat.wall.is_none() && lat.velocity == InitialVelocity::Thermal,
                        });
                        tag += 1;
                    }
                }
            }
        }
    }
}

/// [`particles_from_lattices`] keeping only the sites whose position satisfies `keep` (a rank of
/// a decomposed run makes only its own), each with the tag and the velocity it has in the whole
/// system: the centre-of-mass velocity is summed over every site in tag order first (a pass that
/// stores nothing), so a rank holds O(N/R) particles at the start and the same bits as one process.
pub fn particles_from_lattices_where(
    lattices: &[LatticeSpec],
    temperature: f64,
    seed: u64,
    keep: impl Fn([f64; 3]) -> bool,
) -> Particles {
    // Remove the centre-of-mass velocity of the thermal particles: their total mass and momentum,
    // summed in tag order.
    let mut m_tot = 0.0;
    let mut p = [0.0; 3];
    sites(lattices, temperature, seed, |s| {
        if s.thermal {
            m_tot += s.particle.mass;
        }
    });
    sites(lattices, temperature, seed, |s| {
        if s.thermal {
            for (k, pk) in p.iter_mut().enumerate() {
                *pk += s.particle.mass * s.particle.vel[k];
            }
        }
    });
    let mut ps = Particles::new();
    let mut count = 0;
    sites(lattices, temperature, seed, |mut s| {
        count = s.tag + 1;
        if !keep(s.particle.pos) {
            return;
        }
        if s.thermal && m_tot > 0.0 {
            for (k, pk) in p.iter().enumerate() {
                s.particle.vel[k] -= pk / m_tot;
            }
        }
        ps.push_from_tag(s.tag, s.particle);
    });
    // New particles (splits) continue after the whole system's tags.
    ps.set_next_tag(count);
    ps
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sites kept by a partition of space, put together, are the whole system bit for bit
    /// (tags, positions, velocities after the centre-of-mass correction), and each part continues
    /// the whole system's tag numbering.
    #[test]
    fn a_partition_of_the_sites_is_the_whole_system() {
        let lat = |lo: f64, hi: f64, mass: f64| LatticeSpec {
            lo: [0.0, 0.0, lo],
            hi: [20.0, 20.0, hi],
            cells: [4, 4, 3],
            mass,
            phi: 0.3,
            velocity: InitialVelocity::Thermal,
            smoothing_length: 6.0,
            alternate_mass: None,
            arrangement: Default::default(),
            wall: None,
        };
        let lattices = [lat(0.0, 15.0, 100.0), lat(15.0, 30.0, 50.0)];
        let whole = particles_from_lattices(&lattices, 1.0, 9);
        let mut parts = Particles::new();
        for (lo, hi) in [(f64::MIN, 7.0), (7.0, 21.0), (21.0, f64::MAX)] {
            let part =
                particles_from_lattices_where(&lattices, 1.0, 9, |r| lo <= r[2] && r[2] < hi);
            assert_eq!(part.next_tag(), whole.len() as u64);
            let mut buf = Vec::new();
            part.pack(&(0..part.len()).collect::<Vec<_>>(), &mut buf);
            parts.unpack(&buf, part.len()).unwrap();
        }
        let by_tag = |ps: &Particles| {
            let mut b = Vec::new();
            ps.pack(&ps.indices_by_tag(), &mut b);
            b
        };
        assert_eq!(parts.len(), whole.len());
        assert!(by_tag(&parts) == by_tag(&whole));
    }

    /// A bcc lattice has two sites per cell, and in a periodic box each particle has the 8 nearest
    /// neighbours at √3 a/2 and the 6 next at a of a body-centred cubic lattice of cell a.
    #[test]
    fn a_bcc_lattice_has_the_bcc_neighbour_shells() {
        let a = 2.0;
        let lat = LatticeSpec {
            lo: [0.0; 3],
            hi: [3.0 * a; 3],
            cells: [3, 3, 3],
            arrangement: crate::spec::Arrangement::Bcc,
            mass: 1.0,
            phi: 0.5,
            velocity: InitialVelocity::Zero,
            smoothing_length: 1.0,
            alternate_mass: None,
            wall: None,
        };
        assert_eq!(lat.count(), 54);
        assert!((lat.mean_spacing()[0] - a / 2f64.cbrt()).abs() < 1e-15);
        let ps = particles_from_lattices(&[lat], 1.0, 1);
        assert_eq!(ps.len(), 54);
        assert_eq!(ps.tag, (0..54).collect::<Vec<u64>>());
        let l = 3.0 * a;
        for i in 0..ps.len() {
            let mut shells = [0; 2];
            for j in 0..ps.len() {
                let d2: f64 = (0..3)
                    .map(|k| {
                        let d = (ps.pos[i][k] - ps.pos[j][k]).rem_euclid(l);
                        d.min(l - d).powi(2)
                    })
                    .sum();
                if (d2 - 0.75 * a * a).abs() < 1e-9 {
                    shells[0] += 1;
                } else if (d2 - a * a).abs() < 1e-9 {
                    shells[1] += 1;
                }
            }
            assert_eq!(shells, [8, 6], "particle {i}");
        }
    }
}
