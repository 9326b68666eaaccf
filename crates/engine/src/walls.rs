//! Solid walls of frozen particles with the Morris β boundary condition (MODEL §6; paper Eq. (30)).
//!
//! A wall is a lattice of frozen particles (thickness at least one kernel support) that takes part
//! in the density sums and has a pressure from the equation of state. Its *plane* is where the
//! boundary values hold: the wall velocity (no slip) and the Dirichlet mass fraction φ_wall. For a
//! fluid–wall pair, with d_f and d_w the normal distances of the fluid and the wall particle to the
//! plane, the wall particle carries the linear extrapolation of the fluid field through the plane,
//! which multiplies the pair difference by
//!
//!   β = min(β_max, 1 + d_w/d_f):
//!
//! viscous term v_ij → β (v_i − v_wall), diffusion drift φ_ij → β (φ_i − φ_wall), and both noises by
//! √β (so that the fluctuation–dissipation balance, and with it the stationary variances, do not
//! depend on β). β_max is set per field ([`WallParams`]).
//!
//! This module computes per-pair factors ([`PairBoundary`]) that the momentum and diffusion pair
//! passes read, and the guard that keeps fluid particles on their side of every wall plane.

use crate::geometry::SimBox;
use crate::neighbour::PairList;
use crate::particles::{Kind, Particles, Tag};
use crate::spec::{LatticeSpec, WallParams, WallSpec};
use crate::sweep::PAIR_CHUNK;
use rayon::prelude::*;

/// Which ends of a pair are wall particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WallEnd {
    /// Fluid–fluid pair: no boundary treatment.
    #[default]
    None,
    /// The pair's `i` is the wall particle (the fluid particle is `j`).
    I,
    /// The pair's `j` is the wall particle (the fluid particle is `i`).
    J,
    /// Wall–wall pair: no viscous, diffusive or random exchange (only density).
    Both,
}

/// A wall as the engine uses it: its specification plus the transverse extent of its lattice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// Plane, axis, fluid side and velocity.
    pub spec: WallSpec,
    /// Lower corner of the wall lattice.
    pub lo: [f64; 3],
    /// Upper corner of the wall lattice.
    pub hi: [f64; 3],
}

impl Wall {
    /// Whether position `r` lies over the wall along the transverse axes (the wall plane only
    /// guards particles that face the wall lattice).
    fn faces(&self, r: [f64; 3]) -> bool {
        (0..3)
            .filter(|&k| k != self.spec.axis)
            .all(|k| r[k] >= self.lo[k] && r[k] <= self.hi[k])
    }
}

/// The walls of a simulation, indexed by lattice (group) index.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Walls {
    /// `by_group[g]`: the wall of lattice g, `None` for fluid lattices.
    pub by_group: Vec<Option<Wall>>,
    /// β limits and guard policy.
    pub params: WallParams,
}

impl Walls {
    /// The walls declared by `lattices`.
    pub fn from_lattices(lattices: &[LatticeSpec], params: WallParams) -> Self {
        Self {
            by_group: lattices
                .iter()
                .map(|l| {
                    l.wall.map(|spec| Wall {
                        spec,
                        lo: l.lo,
                        hi: l.hi,
                    })
                })
                .collect(),
            params,
        }
    }

    /// True if there is at least one wall.
    pub fn any(&self) -> bool {
        self.by_group.iter().any(Option::is_some)
    }

    /// The wall a wall particle of group `g` belongs to.
    #[inline]
    pub fn of_group(&self, g: u32) -> Option<&Wall> {
        self.by_group.get(g as usize).and_then(Option::as_ref)
    }
}

/// MODEL §6, Eq. (30): β = min(β_max, 1 + d_w/d_f), with d_f the distance of the fluid particle and
/// d_w that of the wall particle from the wall plane. A fluid particle on (or across) the plane
/// gets β_max.
#[inline]
pub fn beta(d_fluid: f64, d_wall: f64, beta_max: f64) -> f64 {
    if d_fluid <= 0.0 {
        return beta_max;
    }
    (1.0 + d_wall.max(0.0) / d_fluid).min(beta_max)
}

/// Per-pair boundary factors, valid while positions are unchanged.
#[derive(Debug, Clone, Default)]
pub struct PairBoundary {
    /// Which ends are walls.
    pub wall_end: Vec<WallEnd>,
    /// Factor on the viscous velocity difference (√ of it on the velocity noise): 1 for fluid–fluid
    /// pairs, β (with β_max of the velocity condition) for fluid–wall pairs, 0 for wall–wall pairs.
    pub velocity: Vec<f64>,
    /// Factor on the solute drift difference (√ of it on the solute noise): as `velocity` with
    /// β_max of the φ condition.
    pub phi: Vec<f64>,
    /// Indices of the fluid–wall pairs whose fluid end this rank owns, in increasing order
    /// (for the solute balance).
    pub wall_pairs: Vec<u32>,
}

impl PairBoundary {
    /// Evaluate the factors for the current pair list and positions.
    pub fn build(particles: &Particles, pairs: &PairList, walls: &Walls) -> Self {
        let mut out = Self::default();
        out.update(particles, pairs, walls, particles.len());
        out
    }

    /// [`PairBoundary::build`] into the arrays already held (no allocation once they are as
    /// long as the pair list); the balance's pairs are those whose fluid end is among the first
    /// `owned` particles (a rank's own; all of them in one process).
    pub fn update(&mut self, particles: &Particles, pairs: &PairList, walls: &Walls, owned: usize) {
        let n = pairs.len();
        let out = self;
        for (v, fill) in [(&mut out.velocity, 1.0), (&mut out.phi, 1.0)] {
            v.clear();
            v.resize(n, fill);
        }
        out.wall_end.clear();
        out.wall_end.resize(n, WallEnd::None);
        let (kind, pos, group) = (&particles.kind, &particles.pos, &particles.group);
        let bmax_v = walls.params.beta_max_velocity;
        let bmax_phi = walls.params.beta_max_phi;
        out.wall_end
            .par_chunks_mut(PAIR_CHUNK)
            .zip(out.velocity.par_chunks_mut(PAIR_CHUNK))
            .zip(out.phi.par_chunks_mut(PAIR_CHUNK))
            .enumerate()
            .for_each(|(c, ((we, bv), bp))| {
                for k in 0..we.len() {
                    let p = c * PAIR_CHUNK + k;
                    let (a, b) = (pairs.i[p] as usize, pairs.j[p] as usize);
                    let (fluid, wall, end) = match (kind[a], kind[b]) {
                        (Kind::Fluid, Kind::Fluid) => continue,
                        (Kind::Wall, Kind::Wall) => {
                            we[k] = WallEnd::Both;
                            bv[k] = 0.0;
                            bp[k] = 0.0;
                            continue;
                        }
                        (Kind::Fluid, Kind::Wall) => (a, b, WallEnd::J),
                        (Kind::Wall, Kind::Fluid) => (b, a, WallEnd::I),
                    };
                    we[k] = end;
                    let Some(w) = walls.of_group(group[wall]) else {
                        continue;
                    };
                    let ax = w.spec.axis;
                    let d_f = w.spec.fluid_distance(pos[fluid][ax]);
                    let d_w = -w.spec.fluid_distance(pos[wall][ax]);
                    bv[k] = beta(d_f, d_w, bmax_v);
                    bp[k] = beta(d_f, d_w, bmax_phi);
                }
            });
        out.wall_pairs.clear();
        out.wall_pairs.extend((0..n as u32).filter(|&p| {
            let p = p as usize;
            match out.wall_end[p] {
                WallEnd::J => (pairs.i[p] as usize) < owned,
                WallEnd::I => (pairs.j[p] as usize) < owned,
                _ => false,
            }
        }));
    }

    /// Net solute entering the fluid through the walls from pair fluxes `flux` (flux into the
    /// pair's i), over the fluid–wall pairs of every rank: an exact fixed-point sum
    /// ([`crate::exact`]), so the same bits for any order of the pairs and any decomposition.
    /// Collective in a decomposed run.
    pub fn wall_influx(&self, flux: &[f64], comm: &dyn crate::comm::Comm) -> f64 {
        let mut tally = crate::exact::Tally::new();
        tally.open_sums(1);
        for &p in &self.wall_pairs {
            let p = p as usize;
            tally.sums[0].add(match self.wall_end[p] {
                WallEnd::J => flux[p],
                _ => -flux[p],
            });
        }
        comm.sum_tally(&mut tally);
        tally.sums[0].value()
    }
}

/// Soft repulsion of the wall planes on a fluid particle at `r` (MODEL §6, no penetration; a
/// choice of this implementation): U(d) = ε (1 − d/δ)² for distances d < δ from a plane the
/// particle faces, so the force ε·2(1 − d/δ)/δ points away from the wall. It is conservative and
/// short-ranged (δ a fraction of the lattice spacing), so it only touches the rare particle that
/// comes close to the plane; with the reflective guard behind it. Returns the force.
pub fn repulsion(r: [f64; 3], walls: &Walls) -> [f64; 3] {
    let (range, energy) = (walls.params.repulsion_range, walls.params.repulsion_energy);
    let mut f = [0.0; 3];
    if range <= 0.0 || energy <= 0.0 {
        return f;
    }
    for w in walls.by_group.iter().flatten() {
        let d = w.spec.fluid_distance(r[w.spec.axis]).max(0.0);
        if d < range && w.faces(r) {
            f[w.spec.axis] += w.spec.fluid_side * 2.0 * energy * (1.0 - d / range) / range;
        }
    }
    f
}

/// A fluid particle found across a wall plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Storage index.
    pub index: usize,
    /// Its tag.
    pub tag: Tag,
    /// The wall's lattice index.
    pub wall: usize,
    /// How far past the plane it was (positive).
    pub depth: f64,
}

/// MODEL §6, no penetration: find the fluid particles among the first `owned` (a rank's own; all
/// in one process) that are across a wall plane (d_f < 0) while facing the wall lattice, in
/// storage order.
pub fn crossings(particles: &Particles, owned: usize, walls: &Walls) -> Vec<Crossing> {
    let mut out = Vec::new();
    if !walls.any() {
        return out;
    }
    for i in particles.fluid_indices().take_while(|&i| i < owned) {
        let r = particles.pos[i];
        for (g, w) in walls.by_group.iter().enumerate() {
            let Some(w) = w else { continue };
            let d = w.spec.fluid_distance(r[w.spec.axis]);
            if d < 0.0 && w.faces(r) {
                out.push(Crossing {
                    index: i,
                    tag: particles.tag[i],
                    wall: g,
                    depth: -d,
                });
            }
        }
    }
    out
}

/// Reflect a crossed particle back through the plane: position mirrored, the normal component of
/// every given velocity (actual and predicted) reversed relative to the wall's.
pub fn reflect(
    pos: &mut [f64; 3],
    velocities: &mut [&mut [f64; 3]],
    wall: &WallSpec,
    sim_box: &SimBox,
) {
    let ax = wall.axis;
    pos[ax] = 2.0 * wall.plane - pos[ax];
    debug_assert!(!sim_box.periodic[ax], "walls are on non-periodic axes");
    let u = wall.velocity[ax];
    for v in velocities.iter_mut() {
        v[ax] = 2.0 * u - v[ax];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beta_is_one_plus_the_distance_ratio_capped() {
        // Fluid 2 from the plane, wall particle 1 behind it: the wall particle carries the linear
        // extrapolation φ_w + (φ_w − φ_f)/2, so β = 1.5.
        assert_eq!(beta(2.0, 1.0, 3.0), 1.5);
        assert_eq!(beta(0.5, 1.0, 3.0), 3.0);
        assert_eq!(beta(0.5, 1.0, 1.5), 1.5);
        assert_eq!(beta(0.0, 1.0, 1.5), 1.5);
        assert_eq!(beta(-0.1, 1.0, 3.0), 3.0);
    }

    #[test]
    fn reflection_mirrors_position_and_normal_velocity_relative_to_the_wall() {
        let w = WallSpec {
            axis: 2,
            plane: 20.0,
            fluid_side: 1.0,
            velocity: [1.0, 0.0, 0.0],
        };
        let b = SimBox::new([10.0, 10.0, 200.0], [true, true, false]);
        let mut r = [1.0, 2.0, 19.5];
        let mut v = [0.3, 0.2, -0.4];
        reflect(&mut r, &mut [&mut v], &w, &b);
        assert_eq!(r, [1.0, 2.0, 20.5]);
        assert_eq!(v, [0.3, 0.2, 0.4]);
    }
}
