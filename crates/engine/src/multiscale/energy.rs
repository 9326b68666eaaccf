//! The conservative energy a split puts into the fluid (MODEL §8, Boltzmann placement [choice]).
//!
//! At fixed smoothing lengths the pressure forces of Eq. (23) are −∇U with
//! U = Σ_i m_i e(ρ_i), e the specific energy of the EOS ([`specific_energy`]). A split moves mass:
//! the densities around it jump, and so does U; the excess turns into heat that the pair
//! thermostat carries away only over its relaxation time, so an interface that splits often runs
//! hot. The paper's daughters (Eq. (32), uniform in the ball of radius h) put in ≈ 100 k_BT each in
//! the Sec. V fluid and heat the interface by 4–7 % (docs/validation.md). The Boltzmann placement
//! weighs K candidate displacements by exp(−ΔU_k/k_BT), ΔU_k from [`delta_u`].
//!
//! ΔU is computed from the stored densities (the last density pass) plus the kernel terms of the
//! particles removed and added, with the current smoothing lengths.

use crate::eos::specific_energy;
use crate::geometry::SimBox;
use crate::kernel::KernelKind;
use crate::particles::Particles;
use crate::spec::Eos;

/// Particles binned in cells at least `reach` wide, for "who is within r ≤ reach of c" queries.
#[derive(Debug)]
pub struct Locality {
    cells: [usize; 3],
    width: [f64; 3],
    start: Vec<usize>,
    members: Vec<usize>,
}

impl Locality {
    /// Bin all particles in cells no narrower than `reach` (one cell along an axis shorter than
    /// three cells).
    pub fn new(ps: &Particles, sim_box: &SimBox, reach: f64) -> Self {
        let cells: [usize; 3] = std::array::from_fn(|a| {
            let n = (sim_box.lengths[a] / reach).floor() as usize;
            if n < 3 { 1 } else { n }
        });
        let width = std::array::from_fn(|a| sim_box.lengths[a] / cells[a] as f64);
        let mut this = Self {
            cells,
            width,
            start: vec![0; cells[0] * cells[1] * cells[2] + 1],
            members: vec![0; ps.len()],
        };
        let ids: Vec<usize> = ps.pos.iter().map(|&r| this.cell_of(r)).collect();
        for &c in &ids {
            this.start[c + 1] += 1;
        }
        for c in 0..this.start.len() - 1 {
            this.start[c + 1] += this.start[c];
        }
        let mut fill = this.start.clone();
        for (i, &c) in ids.iter().enumerate() {
            this.members[fill[c]] = i;
            fill[c] += 1;
        }
        this
    }

    fn coord(&self, r: [f64; 3], a: usize) -> usize {
        let k = (r[a] / self.width[a]).floor();
        (k.max(0.0) as usize).min(self.cells[a] - 1)
    }

    fn cell_of(&self, r: [f64; 3]) -> usize {
        let [x, y, z] = [0, 1, 2].map(|a| self.coord(r, a));
        (x * self.cells[1] + y) * self.cells[2] + z
    }

    /// The cells around the one holding `c` (itself and its neighbours; each once).
    fn cells_around(&self, sim_box: &SimBox, c: [f64; 3]) -> Vec<usize> {
        let around = |a: usize| -> Vec<usize> {
            let n = self.cells[a];
            let k = self.coord(c, a);
            if n == 1 {
                vec![0]
            } else if sim_box.periodic[a] {
                vec![(k + n - 1) % n, k, (k + 1) % n]
            } else {
                (k.saturating_sub(1)..=(k + 1).min(n - 1)).collect()
            }
        };
        let (xs, ys, zs) = (around(0), around(1), around(2));
        let mut out = Vec::with_capacity(xs.len() * ys.len() * zs.len());
        for &x in &xs {
            for &y in &ys {
                for &z in &zs {
                    out.push((x * self.cells[1] + y) * self.cells[2] + z);
                }
            }
        }
        out
    }

    /// Storage indices of the particles within `radius` (≤ the binning reach) of `c`, sorted by
    /// tag (so sums over them do not depend on storage order).
    pub fn within(&self, ps: &Particles, sim_box: &SimBox, c: [f64; 3], radius: f64) -> Vec<usize> {
        let mut out = Vec::new();
        for cell in self.cells_around(sim_box, c) {
            for &i in &self.members[self.start[cell]..self.start[cell + 1]] {
                if distance(sim_box, ps.pos[i], c) < radius {
                    out.push(i);
                }
            }
        }
        out.sort_unstable_by_key(|&i| ps.tag[i]);
        out
    }
}

/// Positions that a split/merge pass adds, in the order it adds them, binned in the cells of a
/// [`Locality`]: an event looks at the ones in the cells around it rather than at all of them
/// (a pass with E events then costs O(E), not O(E²), which matters at start-up, when a whole
/// zone of a large box changes resolution in one step).
#[derive(Debug)]
pub struct Placed<'a> {
    loc: &'a Locality,
    sim_box: &'a SimBox,
    pos: Vec<[f64; 3]>,
    by_cell: Vec<Vec<usize>>,
}

impl<'a> Placed<'a> {
    /// None placed yet.
    pub fn new(loc: &'a Locality, sim_box: &'a SimBox) -> Self {
        let cells = loc.cells[0] * loc.cells[1] * loc.cells[2];
        Self {
            loc,
            sim_box,
            pos: Vec::new(),
            by_cell: vec![Vec::new(); cells],
        }
    }

    /// Record a position (wrapped into the box).
    pub fn push(&mut self, r: [f64; 3]) {
        let cell = self.loc.cell_of(r);
        self.by_cell[cell].push(self.pos.len());
        self.pos.push(r);
    }

    /// The indices (in the order placed) of every position in the cells around `c`: a superset
    /// of those within the binning reach of `c`. The others are farther than one cell, at least
    /// the reach, so the kernel sums that use these see the same nonzero terms, in the same
    /// order, as a sum over all positions placed.
    pub fn around(&self, c: [f64; 3]) -> Vec<usize> {
        let mut out: Vec<usize> = self
            .loc
            .cells_around(self.sim_box, c)
            .into_iter()
            .flat_map(|cell| self.by_cell[cell].iter().copied())
            .collect();
        out.sort_unstable();
        out
    }

    /// The positions of [`Placed::around`].
    pub fn positions_around(&self, c: [f64; 3]) -> Vec<[f64; 3]> {
        self.around(c).into_iter().map(|k| self.pos[k]).collect()
    }
}

/// Minimum-image distance |a − b|.
pub(crate) fn distance(sim_box: &SimBox, a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sim_box.min_image(a, b);
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// A particle a trial change adds.
#[derive(Debug, Clone, Copy)]
pub struct Added {
    /// Position.
    pub pos: [f64; 3],
    /// Mass.
    pub mass: f64,
    /// Smoothing length.
    pub h: f64,
}

/// What the energy of one trial needs.
#[derive(Debug, Clone, Copy)]
pub struct EnergyContext<'a> {
    /// The particles before the change (densities from the last density pass).
    pub particles: &'a Particles,
    /// The box.
    pub sim_box: &'a SimBox,
    /// The kernel.
    pub kernel: KernelKind,
    /// The equation of state.
    pub eos: &'a Eos,
}

/// ΔU of removing `removed` and adding `added`, U = Σ_i m_i e(ρ_i) (see the module docs);
/// `near` must hold every particle within the kernel reach of a removed or added one.
pub fn delta_u(ctx: &EnergyContext<'_>, near: &[usize], removed: &[usize], added: &[Added]) -> f64 {
    let ps = ctx.particles;
    let w = |a: [f64; 3], ha: f64, b: [f64; 3], hb: f64| {
        ctx.kernel.w(distance(ctx.sim_box, a, b), 0.5 * (ha + hb))
    };
    let e = |rho: f64| specific_energy(ctx.eos, rho);
    let mut du = 0.0;
    for &k in near {
        if removed.contains(&k) {
            du -= ps.mass[k] * e(ps.rho[k]);
            continue;
        }
        let (rk, hk) = (ps.pos[k], ps.h[k]);
        let mut d_rho = 0.0;
        for a in added {
            d_rho += a.mass * w(rk, hk, a.pos, a.h);
        }
        for &r in removed {
            d_rho -= ps.mass[r] * w(rk, hk, ps.pos[r], ps.h[r]);
        }
        if d_rho != 0.0 {
            du += ps.mass[k] * (e(ps.rho[k] + d_rho) - e(ps.rho[k]));
        }
    }
    for a in added {
        let mut rho: f64 = added
            .iter()
            .map(|b| b.mass * w(a.pos, a.h, b.pos, b.h))
            .sum();
        for &k in near {
            if !removed.contains(&k) {
                rho += ps.mass[k] * w(a.pos, a.h, ps.pos[k], ps.h[k]);
            }
        }
        du += a.mass * e(rho);
    }
    du
}

/// MODEL §2, Eq. (34) for the particles a change adds: the smoothing lengths
/// h_a = h_0 ν_a^(−1/3), ν_a = Σ_b W(r_ab, h_a) (self term and the other added particles
/// included, `removed` left out), that the per-step update h ← h_0 ν^(−1/3) settles at when the
/// surroundings are held fixed. Found by iterating that same map from the given `added[a].h`
/// (it contracts fast: ν depends on h only through the kernel's shape) and kept within
/// [`h_min`, `h_max`]. `surroundings.near` must hold every particle within the support of
/// `h_max` of an added one.
///
/// Why (docs/validation.md, "Interface heating"): a new particle given h/n^(1/3) (a daughter) or
/// n^(1/3) × the mean h (a merged particle) is 17–34 % off the value the update reaches one
/// step later; its density and pressure then jump twice in two steps, and the work of those
/// jumps heats the interface.
pub fn settled_h(
    ctx: &EnergyContext<'_>,
    surroundings: Surroundings<'_>,
    added: &mut [Added],
    h0: f64,
    (h_min, h_max): (f64, f64),
) {
    let ps = ctx.particles;
    let Surroundings { near, gone, placed } = surroundings;
    let around: Vec<[f64; 3]> = near
        .iter()
        .filter(|&&k| !gone(k))
        .map(|&k| ps.pos[k])
        .chain(placed.iter().copied())
        .collect();
    for _ in 0..MAX_SETTLE_ITERATIONS {
        let next: Vec<f64> = added
            .iter()
            .map(|a| {
                let w = |r: [f64; 3]| ctx.kernel.w(distance(ctx.sim_box, a.pos, r), a.h);
                let nu: f64 = around.iter().map(|&r| w(r)).sum::<f64>()
                    + added.iter().map(|b| w(b.pos)).sum::<f64>();
                (h0 / nu.cbrt()).clamp(h_min, h_max)
            })
            .collect();
        let mut change = 0.0f64;
        for (a, h) in added.iter_mut().zip(next) {
            change = change.max((h - a.h).abs() / a.h);
            a.h = h;
        }
        if change < SETTLE_TOLERANCE {
            break;
        }
    }
}

/// The particles around a change, as [`settled_h`] sees them.
#[derive(Clone, Copy)]
pub struct Surroundings<'a> {
    /// Storage indices of the particles nearby (see [`Locality::within`]).
    pub near: &'a [usize],
    /// True for a particle that this change or an earlier one of the same pass removes.
    pub gone: &'a dyn Fn(usize) -> bool,
    /// Positions of the particles that earlier changes of the same pass add.
    pub placed: &'a [[f64; 3]],
}

impl std::fmt::Debug for Surroundings<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Surroundings")
            .field("near", &self.near.len())
            .field("placed", &self.placed.len())
            .finish()
    }
}

/// Iterations of [`settled_h`] at most (it needs 3–6 in the Sec. V fluid).
const MAX_SETTLE_ITERATIONS: usize = 30;
/// Relative change of h at which [`settled_h`] stops.
const SETTLE_TOLERANCE: f64 = 1e-9;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::{Kind, NewParticle};

    #[test]
    fn delta_u_matches_the_energy_recomputed_from_scratch() {
        let b = SimBox::new([30.0, 30.0, 30.0], [true; 3]);
        let mut ps = Particles::new();
        let mut k = 0u64;
        for x in 0..5 {
            for y in 0..5 {
                for z in 0..5 {
                    k = k
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let j = (k >> 40) as f64 / (1u64 << 24) as f64 - 0.5;
                    ps.push(NewParticle {
                        kind: Kind::Fluid,
                        pos: [
                            6.0 * x as f64 + j,
                            6.0 * y as f64 - j,
                            6.0 * z as f64 + 0.5 * j,
                        ],
                        vel: [0.0; 3],
                        mass: 172.8,
                        phi: 0.5,
                        h: 7.0 + 0.3 * j,
                        group: 0,
                    });
                }
            }
        }
        let kernel = KernelKind::CubicSpline;
        let rho_all = |ps: &Particles| -> Vec<f64> {
            (0..ps.len())
                .map(|i| {
                    (0..ps.len())
                        .map(|j| {
                            let r = distance(&b, ps.pos[i], ps.pos[j]);
                            ps.mass[j] * kernel.w(r, 0.5 * (ps.h[i] + ps.h[j]))
                        })
                        .sum()
                })
                .collect()
        };
        ps.rho = rho_all(&ps);
        let eos = Eos::default();
        let u = |ps: &Particles, rho: &[f64]| -> f64 {
            (0..ps.len())
                .map(|i| ps.mass[i] * specific_energy(&eos, rho[i]))
                .sum()
        };
        // Split particle 62 into two at ±Δr.
        let (i, dr) = (62usize, [1.5, -0.7, 2.0]);
        let h_d = ps.h[i] / 2f64.cbrt();
        let added = [0, 1].map(|s| {
            let sign = if s == 0 { 1.0 } else { -1.0 };
            Added {
                pos: std::array::from_fn(|a| ps.pos[i][a] + sign * dr[a]),
                mass: 86.4,
                h: h_d,
            }
        });
        let ctx = EnergyContext {
            particles: &ps,
            sim_box: &b,
            kernel,
            eos: &eos,
        };
        let loc = Locality::new(&ps, &b, 10.0);
        let near: Vec<usize> = (0..ps.len()).collect();
        let near_grid = loc.within(&ps, &b, ps.pos[i], 9.9);
        assert!(near_grid.len() < near.len() && near_grid.contains(&i));
        let got = delta_u(&ctx, &near, &[i], &added);
        // From scratch.
        let mut q = ps.clone();
        let keep: Vec<bool> = (0..q.len()).map(|k| k != i).collect();
        q.retain_mask(&keep);
        for a in &added {
            q.push(NewParticle {
                kind: Kind::Fluid,
                pos: b.wrap(a.pos),
                vel: [0.0; 3],
                mass: a.mass,
                phi: 0.5,
                h: a.h,
                group: 0,
            });
        }
        let want = u(&q, &rho_all(&q)) - u(&ps, &ps.rho);
        assert!(
            (got - want).abs() < 1e-9 * want.abs().max(1.0),
            "{got} vs {want}"
        );
    }

    #[test]
    fn placed_around_holds_every_position_within_the_reach_in_the_order_placed() {
        let b = SimBox::new([40.0, 30.0, 25.0], [true, true, false]);
        let mut ps = Particles::new();
        ps.push(NewParticle {
            kind: Kind::Fluid,
            pos: [1.0, 1.0, 1.0],
            vel: [0.0; 3],
            mass: 1.0,
            phi: 0.5,
            h: 1.0,
            group: 0,
        });
        let reach = 7.0;
        let loc = Locality::new(&ps, &b, reach);
        let mut placed = Placed::new(&loc, &b);
        let mut rng = crate::testing::Uniform::new(12345u64);
        let mut next = || rng.next_f64();
        let pts: Vec<[f64; 3]> = (0..400)
            .map(|_| [40.0 * next(), 30.0 * next(), 25.0 * next()])
            .collect();
        for &p in &pts {
            placed.push(p);
        }
        for &c in pts.iter().step_by(7) {
            let got = placed.around(c);
            assert!(
                got.windows(2).all(|w| w[0] < w[1]),
                "not in the order placed"
            );
            for (q, &p) in pts.iter().enumerate() {
                if distance(&b, p, c) < reach {
                    assert!(got.contains(&q), "{p:?} within {reach} of {c:?} missed");
                }
            }
        }
    }
}
