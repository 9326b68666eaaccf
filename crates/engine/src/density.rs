//! Mass and number densities by kernel summation (MODEL §2, Eqs. (3) and (34)).

use crate::geometry::SimBox;
use crate::kernel::KernelKind;
use crate::neighbour::PairList;
use crate::particles::Particles;
use crate::sweep::{PAIR_CHUNK, reduce_pairwise};
use rayon::prelude::*;
use std::ops::AddAssign;

/// Contribution of one neighbour to a particle's mass and number density.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Sums {
    rho: f64,
    nu: f64,
}

impl AddAssign for Sums {
    fn add_assign(&mut self, o: Self) {
        self.rho += o.rho;
        self.nu += o.nu;
    }
}

/// Eq. (3) and (34): fill `ρ_i = Σ_j m_j W(r_ij, h_ij)` and `ν_i = Σ_j W(r_ij, h_i)`, self terms and
/// wall particles included, h_ij = (h_i + h_j)/2.
///
/// (Not m_i Σ_j W: in a mixed-mass region that is off by up to a factor 2, MODEL §2.)
pub fn compute_densities(
    particles: &mut Particles,
    pairs: &PairList,
    sim_box: &SimBox,
    kernel: KernelKind,
) {
    let n = pairs.len();
    // Per pair: contribution [to ρ, to ν] of the other end, for end i and end j.
    let mut to_i = vec![Sums::default(); n];
    let mut to_j = vec![Sums::default(); n];
    {
        let (pos, mass, h) = (&particles.pos, &particles.mass, &particles.h);
        to_i.par_chunks_mut(PAIR_CHUNK)
            .zip(to_j.par_chunks_mut(PAIR_CHUNK))
            .enumerate()
            .for_each(|(c, (ti, tj))| {
                for k in 0..ti.len() {
                    let p = c * PAIR_CHUNK + k;
                    let (a, b) = (pairs.i[p] as usize, pairs.j[p] as usize);
                    let d = pairs.displacement(p, pos, sim_box);
                    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    let w_ij = kernel.w(r, 0.5 * (h[a] + h[b]));
                    ti[k] = Sums {
                        rho: mass[b] * w_ij,
                        nu: kernel.w(r, h[a]),
                    };
                    tj[k] = Sums {
                        rho: mass[a] * w_ij,
                        nu: kernel.w(r, h[b]),
                    };
                }
            });
    }
    let mut acc: Vec<Sums> = (0..particles.len())
        .map(|a| {
            let w0 = kernel.w(0.0, particles.h[a]);
            Sums {
                rho: particles.mass[a] * w0,
                nu: w0,
            }
        })
        .collect();
    reduce_pairwise(&pairs.incidence, &to_i, &to_j, &mut acc);
    for (a, s) in acc.into_iter().enumerate() {
        particles.rho[a] = s.rho;
        particles.nu[a] = s.nu;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbour::build_pairs;
    use crate::particles::{Kind, NewParticle};

    /// Simple-cubic lattice of spacing a, mass m, h = 1.2 a in a periodic box of n³ cells.
    fn lattice(n: usize, a: f64, m: f64) -> (Particles, SimBox) {
        let mut ps = Particles::new();
        for iz in 0..n {
            for iy in 0..n {
                for ix in 0..n {
                    ps.push(NewParticle {
                        kind: Kind::Fluid,
                        pos: [
                            (ix as f64 + 0.5) * a,
                            (iy as f64 + 0.5) * a,
                            (iz as f64 + 0.5) * a,
                        ],
                        vel: [0.0; 3],
                        mass: m,
                        phi: 0.5,
                        h: 1.2 * a,
                        group: 0,
                    });
                }
            }
        }
        let l = n as f64 * a;
        (ps, SimBox::new([l; 3], [true; 3]))
    }

    #[test]
    fn lattice_density_is_close_to_mass_over_cell_volume() {
        // The paper's m = 100 case: a = 5, ρ = 100/125 = 0.8. SPH summation on a lattice with
        // h = 1.2a reproduces it to within the kernel's lattice-sum error: 0.08 % (cubic spline),
        // 0.54 % (Lucy), 1.75 % (Wendland C2).
        for kernel in KernelKind::ALL {
            let (mut ps, sim_box) = lattice(10, 5.0, 100.0);
            let cut: Vec<f64> = ps.h.iter().map(|&h| kernel.support(h)).collect();
            let pairs = build_pairs(&ps.pos, &cut, &sim_box).unwrap();
            compute_densities(&mut ps, &pairs, &sim_box, kernel);
            for &rho in &ps.rho {
                let tol = match kernel {
                    KernelKind::CubicSpline => 0.002,
                    KernelKind::Lucy => 0.007,
                    KernelKind::WendlandC2 => 0.02,
                };
                assert!((rho / 0.8 - 1.0).abs() < tol, "{kernel:?}: ρ = {rho}");
            }
            // ν ≈ 1/a³ likewise, and all particles are equivalent on the lattice.
            let nu0 = ps.nu[0];
            assert!((nu0 * 125.0 - 1.0).abs() < 0.02);
            assert!(ps.nu.iter().all(|&nu| (nu - nu0).abs() < 1e-12 * nu0));
        }
    }
}
