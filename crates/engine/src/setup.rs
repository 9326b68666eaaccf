//! Initial conditions: particles from lattice specifications.

use crate::particles::{Kind, NewParticle, Particles};
use crate::spec::LatticeSpec;

/// Fill a particle store from cell-centred lattices, in input order, x fastest then y then z.
/// Tags are assigned in that order, starting at 0.
pub fn particles_from_lattices(lattices: &[LatticeSpec]) -> Particles {
    let mut ps = Particles::new();
    for lat in lattices {
        let a = lat.spacing();
        for iz in 0..lat.cells[2] {
            for iy in 0..lat.cells[1] {
                for ix in 0..lat.cells[0] {
                    let c = [ix, iy, iz];
                    ps.push(NewParticle {
                        kind: Kind::Fluid,
                        pos: std::array::from_fn(|k| lat.lo[k] + (c[k] as f64 + 0.5) * a[k]),
                        vel: [0.0; 3],
                        mass: lat.mass_at(c),
                        phi: lat.phi,
                        h: lat.smoothing_length,
                    });
                }
            }
        }
    }
    ps
}
