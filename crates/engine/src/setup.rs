//! Initial conditions: particles from lattice specifications, thermal velocities.

use crate::noise::{Purpose, Stream, normals4};
use crate::particles::{Kind, NewParticle, Particles};
use crate::spec::{InitialVelocity, LatticeSpec};

/// Fill a particle store from cell-centred lattices, in input order, x fastest then y then z.
/// Tags are assigned in that order, starting at 0.
///
/// Lattices with `velocity = Thermal` get Maxwell velocities at `temperature`: each component
/// √(k_BT/m) ξ with ξ from the particle's own counter stream (seed, initial-velocity purpose,
/// tag), so they do not depend on storage order; then the centre-of-mass velocity of those
/// particles is removed so that their total momentum is zero.
pub fn particles_from_lattices(lattices: &[LatticeSpec], temperature: f64, seed: u64) -> Particles {
    let stream = Stream::new(seed, Purpose::InitialVelocity, 0);
    let mut ps = Particles::new();
    let mut thermal = Vec::new();
    for (group, lat) in lattices.iter().enumerate() {
        let a = lat.spacing();
        for iz in 0..lat.cells[2] {
            for iy in 0..lat.cells[1] {
                for ix in 0..lat.cells[0] {
                    let c = [ix, iy, iz];
                    let mass = lat.mass_at(c);
                    let tag = ps.next_tag();
                    let vel = match (lat.wall, lat.velocity) {
                        (Some(w), _) => w.velocity,
                        (None, InitialVelocity::Zero) => [0.0; 3],
                        (None, InitialVelocity::Thermal) => {
                            let xi = normals4(stream.particle_words(tag, 0));
                            let s = (temperature / mass).sqrt();
                            [s * xi[0], s * xi[1], s * xi[2]]
                        }
                    };
                    let i = ps.len();
                    ps.push(NewParticle {
                        kind: if lat.wall.is_some() {
                            Kind::Wall
                        } else {
                            Kind::Fluid
                        },
                        pos: std::array::from_fn(|k| lat.lo[k] + (c[k] as f64 + 0.5) * a[k]),
                        vel,
                        mass,
                        phi: lat.phi,
                        h: lat.smoothing_length,
                        group: group as u32,
                    });
                    if lat.wall.is_none() && lat.velocity == InitialVelocity::Thermal {
                        thermal.push(i);
                    }
                }
            }
        }
    }
    // Remove the centre-of-mass velocity of the thermal particles.
    let m_tot: f64 = thermal.iter().map(|&i| ps.mass[i]).sum();
    if m_tot > 0.0 {
        let mut p = [0.0; 3];
        for &i in &thermal {
            for (k, pk) in p.iter_mut().enumerate() {
                *pk += ps.mass[i] * ps.vel[i][k];
            }
        }
        for &i in &thermal {
            for (k, pk) in p.iter().enumerate() {
                ps.vel[i][k] -= pk / m_tot;
            }
        }
    }
    ps
}
