//! Domain decomposition (issue #18): the box cut into a grid of rectangular subdomains, one per
//! rank, each rank owning the particles inside its subdomain and holding copies (ghosts) of the
//! particles of other ranks that lie within the ghost width of it.
//!
//! Why this is enough for a decomposition-independent trajectory: at a list build every owned
//! particle lies in its subdomain, and each of its partners lies within the list's cutoff
//! `r_c` (support + skin) of it, hence within `r_c` of the subdomain. With a ghost width `w ≥
//! r_c`, every pair of an owned particle is therefore found on its rank, with the same periodic
//! image as in one process (the search runs over the global periodic box). Each particle's sums
//! walk its pairs in the order of the partners' tags (`PairList::order_by_partner`) and each pair
//! value depends on the pair alone, so an owned particle's sums are the single-process sums bit
//! for bit, whichever rank owns it and whichever ranks its partners live on.
//!
//! The grid is chosen as LAMMPS's `procs2box` does, by the smallest surface of a subdomain (the
//! ghost volume per particle), among the grids whose split axes leave every subdomain at least
//! `w` thick; a box that admits none is refused with the largest number of ranks it admits.

use crate::geometry::SimBox;

/// Why a box cannot be split over the requested ranks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecompositionError {
    /// No rank at all.
    #[error("the number of ranks is 0: run with at least one rank")]
    NoRanks,
    /// Every grid of `ranks` subdomains has one thinner than the ghost width.
    #[error(
        "{ranks} ranks cannot split this box ({lengths:?}, splittable axes {axes}): every grid of \
         {ranks} subdomains has one thinner than the ghost width {ghost_width} (the list cutoff, \
         support + skin), so ghosts would come from beyond the next subdomain; run on at most \
         {largest} ranks, or on a larger box"
    )]
    TooThin {
        /// The ranks asked for.
        ranks: usize,
        /// The box's edge lengths.
        lengths: [f64; 3],
        /// The axes that may be split, as letters (e.g. `xyz`, or `z` for slabs).
        axes: String,
        /// The ghost width.
        ghost_width: f64,
        /// The largest number of ranks (≤ `ranks`) the box admits.
        largest: usize,
    },
}

/// With a variable h, the ghost width allows supports this much larger than the lattices' (h
/// follows ν^(−1/3): a 25 % larger support is a number density half the lattice's).
pub const VARIABLE_H_ROOM: f64 = 1.25;

/// A grid of `grid[0] × grid[1] × grid[2]` equal subdomains of a box; rank
/// `r = x + grid[0] (y + grid[1] z)` holds the subdomain with grid coordinates `(x, y, z)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decomposition {
    /// Subdomains along each axis.
    pub grid: [usize; 3],
    /// The box that is split.
    pub sim_box: SimBox,
    /// Distance within which a particle of another subdomain is a ghost here (≥ the list cutoff).
    pub ghost_width: f64,
}

impl Decomposition {
    /// The grid for `ranks` subdomains of `sim_box` with ghost width `ghost_width`, splitting only
    /// the axes set in `axes` (all three for a uniform fluid; the interface normal alone gives
    /// slabs for a multiscale box): the grid of smallest subdomain surface among those whose
    /// split axes leave each subdomain at least `ghost_width` thick (ties: the earlier grid in
    /// lexicographic order of `(grid[0], grid[1], grid[2])`).
    pub fn choose(
        sim_box: SimBox,
        ranks: usize,
        ghost_width: f64,
        axes: [bool; 3],
    ) -> Result<Self, DecompositionError> {
        if ranks == 0 {
            return Err(DecompositionError::NoRanks);
        }
        if let Some(grid) = best_grid(&sim_box, ranks, ghost_width, axes) {
            return Ok(Self {
                grid,
                sim_box,
                ghost_width,
            });
        }
        let largest = (1..ranks)
            .rev()
            .find(|&r| best_grid(&sim_box, r, ghost_width, axes).is_some())
            .unwrap_or(1);
        Err(DecompositionError::TooThin {
            ranks,
            lengths: sim_box.lengths,
            axes: (0..3)
                .filter(|&k| axes[k])
                .map(|k| ['x', 'y', 'z'][k])
                .collect(),
            ghost_width,
            largest,
        })
    }

    /// The decomposition of a run of `spec` over `ranks` ranks: ghost width the largest list
    /// cutoff of its lattices (support of the largest h + skin; with a variable h, support ×
    /// [`VARIABLE_H_ROOM`] + skin), widened by 10⁻⁹ of itself so that a partner at the cutoff to
    /// the last bit is a ghost too; every axis may be split.
    pub fn for_spec(spec: &crate::spec::SimSpec, ranks: usize) -> Result<Self, DecompositionError> {
        let h_max = spec
            .lattices
            .iter()
            .map(|l| l.smoothing_length)
            .fold(0.0, f64::max);
        let skin = match spec.run.motion {
            crate::spec::Motion::Moving => spec.neighbour.skin,
            crate::spec::Motion::Fixed => 0.0,
        };
        // A variable h moves with the density (MODEL §2): room for supports 25 % above the
        // lattices' (each list build checks that none has outgrown it).
        let room = if spec.smoothing.variable {
            VARIABLE_H_ROOM
        } else {
            1.0
        };
        let w = (room * spec.kernel.support(h_max) + skin) * (1.0 + 1e-9);
        Self::choose(spec.sim_box, ranks, w, [true; 3])
    }

    /// The number of subdomains (ranks).
    pub fn ranks(&self) -> usize {
        self.grid.iter().product()
    }

    /// The grid coordinates of `rank`'s subdomain.
    pub fn coords(&self, rank: usize) -> [usize; 3] {
        let [gx, gy, _] = self.grid;
        [rank % gx, (rank / gx) % gy, rank / (gx * gy)]
    }

    /// The rank holding the subdomain at grid coordinates `c`.
    pub fn rank_at(&self, c: [usize; 3]) -> usize {
        c[0] + self.grid[0] * (c[1] + self.grid[1] * c[2])
    }

    /// The lower and upper corners of `rank`'s subdomain. Along a bounded axis the first and
    /// last subdomains reach to −∞ and +∞ (wall particles outside `[0, L)` are theirs, as
    /// [`Decomposition::owner`] has it).
    pub fn bounds(&self, rank: usize) -> ([f64; 3], [f64; 3]) {
        let c = self.coords(rank);
        let (l, p, periodic) = (self.sim_box.lengths, self.grid, self.sim_box.periodic);
        let lo = std::array::from_fn(|k| {
            if c[k] == 0 && !periodic[k] {
                f64::NEG_INFINITY
            } else {
                l[k] * c[k] as f64 / p[k] as f64
            }
        });
        let hi = std::array::from_fn(|k| {
            if c[k] + 1 == p[k] && !periodic[k] {
                f64::INFINITY
            } else {
                l[k] * (c[k] + 1) as f64 / p[k] as f64
            }
        });
        (lo, hi)
    }

    /// The grid cell of coordinate `x` along axis `k`: `floor(x p / L)`, wrapped along a
    /// periodic axis and clamped into the grid along a bounded one (where wall particles may lie
    /// outside `[0, L)`).
    fn cell(&self, k: usize, x: f64) -> usize {
        let (l, p) = (self.sim_box.lengths[k], self.grid[k]);
        let c = (x * p as f64 / l).floor();
        if self.sim_box.periodic[k] {
            // An integer remainder (a float one is a library call, `fmod`); c is a whole number
            // far inside i64's range for any position of a checked run.
            (c as i64).rem_euclid(p as i64) as usize
        } else {
            c.clamp(0.0, (p - 1) as f64) as usize
        }
    }

    /// The rank that owns a particle at `pos`.
    pub fn owner(&self, pos: [f64; 3]) -> usize {
        self.rank_at(std::array::from_fn(|k| self.cell(k, pos[k])))
    }

    /// The distance from `pos` to `rank`'s subdomain: per axis, the distance to the subdomain's
    /// interval (through the nearest periodic image along a periodic axis), then the Euclidean
    /// norm of the three, so a corner ghost is a ghost only if it is within reach of the corner.
    pub fn distance(&self, pos: [f64; 3], rank: usize) -> f64 {
        let (lo, hi) = self.bounds(rank);
        let mut d2 = 0.0;
        for k in 0..3 {
            let x = pos[k];
            let d = if x >= lo[k] && x < hi[k] {
                0.0
            } else if self.sim_box.periodic[k] {
                let l = self.sim_box.lengths[k];
                ((lo[k] - x).rem_euclid(l)).min((x - hi[k]).rem_euclid(l))
            } else if x < lo[k] {
                lo[k] - x
            } else {
                x - hi[k]
            };
            d2 += d * d;
        }
        d2.sqrt()
    }

    /// The ranks other than `owner` that hold a particle at `pos` as a ghost (those whose
    /// subdomain lies within the ghost width of it), in increasing order, written into `out`.
    /// Only the (at most 26) subdomains next to the one containing `pos` are tested: every
    /// subdomain is at least the ghost width thick along a split axis ([`Decomposition::choose`]),
    /// so none further away can be within reach. O(1) per particle for any number of ranks.
    pub fn ghost_ranks(&self, pos: [f64; 3], owner: usize, out: &mut Vec<usize>) {
        out.clear();
        let c: [usize; 3] = std::array::from_fn(|k| self.cell(k, pos[k]));
        let near = |k: usize| {
            let (p, periodic) = (self.grid[k] as i64, self.sim_box.periodic[k]);
            let mut v = [usize::MAX; 3];
            for (slot, d) in v.iter_mut().zip(-1i64..=1) {
                let x = c[k] as i64 + d;
                if periodic {
                    *slot = x.rem_euclid(p) as usize;
                } else if (0..p).contains(&x) {
                    *slot = x as usize;
                }
            }
            // Along a periodic axis of one or two subdomains the neighbours repeat (c − 1 and
            // c + 1 are the same subdomain, or c itself): test each subdomain once. At a list
            // build this is every owned particle's call, and a 2-rank slab grid would otherwise
            // measure 27 distances where 2 are distinct (1.6 % of a rank's instructions per step
            // at N = 64 000).
            if v[2] == v[0] || v[2] == v[1] {
                v[2] = usize::MAX;
            }
            if v[1] == v[0] {
                v[1] = usize::MAX;
            }
            v
        };
        let (nx, ny, nz) = (near(0), near(1), near(2));
        for &z in nz.iter().filter(|&&z| z != usize::MAX) {
            for &y in ny.iter().filter(|&&y| y != usize::MAX) {
                for &x in nx.iter().filter(|&&x| x != usize::MAX) {
                    let r = self.rank_at([x, y, z]);
                    if r != owner && self.distance(pos, r) < self.ghost_width {
                        out.push(r);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// The grid of smallest subdomain surface for `ranks`, or `None` if every grid has a subdomain
/// thinner than `w` along a split axis.
fn best_grid(b: &SimBox, ranks: usize, w: f64, axes: [bool; 3]) -> Option<[usize; 3]> {
    let l = b.lengths;
    let mut best: Option<([usize; 3], f64)> = None;
    for px in divisors(ranks) {
        for py in divisors(ranks / px) {
            let g = [px, py, ranks / (px * py)];
            let fits = (0..3).all(|k| g[k] == 1 || (axes[k] && l[k] / g[k] as f64 >= w));
            if !fits {
                continue;
            }
            let s = [l[0] / g[0] as f64, l[1] / g[1] as f64, l[2] / g[2] as f64];
            let surface = s[0] * s[1] + s[1] * s[2] + s[0] * s[2];
            if best.is_none_or(|(_, a)| surface < a) {
                best = Some((g, surface));
            }
        }
    }
    best.map(|(g, _)| g)
}

/// The divisors of `n` in increasing order.
fn divisors(n: usize) -> impl Iterator<Item = usize> {
    (1..=n).filter(move |d| n.is_multiple_of(*d))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(l: f64) -> SimBox {
        SimBox::new([l; 3], [true; 3])
    }

    #[test]
    fn grids_minimise_the_surface_and_respect_the_axes() {
        let d = |b, r, axes| Decomposition::choose(b, r, 1.0, axes).unwrap().grid;
        assert_eq!(d(cube(10.0), 1, [true; 3]), [1, 1, 1]);
        assert_eq!(d(cube(10.0), 2, [true; 3]), [1, 1, 2]);
        assert_eq!(d(cube(10.0), 4, [true; 3]), [1, 2, 2]);
        assert_eq!(d(cube(10.0), 8, [true; 3]), [2, 2, 2]);
        // A long box is cut across its length.
        let long = SimBox::new([5.0, 5.0, 40.0], [true, true, false]);
        assert_eq!(d(long, 4, [true; 3]), [1, 1, 4]);
        // Slabs along z only.
        assert_eq!(d(cube(10.0), 3, [false, false, true]), [1, 1, 3]);
    }

    #[test]
    fn thin_subdomains_are_refused_with_the_largest_usable_count() {
        // 10 / 4 = 2.5 < 3: four slabs are too thin; three (3.33) fit.
        let e = Decomposition::choose(cube(10.0), 4, 3.0, [false, false, true]).unwrap_err();
        assert_eq!(
            e,
            DecompositionError::TooThin {
                ranks: 4,
                lengths: [10.0; 3],
                axes: "z".into(),
                ghost_width: 3.0,
                largest: 3
            }
        );
        assert!(e.to_string().contains("run on at most 3 ranks"), "{e}");
        // Along all axes 4 = 2 × 2 × 1 fits.
        Decomposition::choose(cube(10.0), 4, 3.0, [true; 3]).unwrap();
        // A prime count larger than any axis admits.
        let e = Decomposition::choose(cube(10.0), 7, 3.0, [true; 3]).unwrap_err();
        assert!(
            matches!(e, DecompositionError::TooThin { largest: 6, .. }),
            "{e}"
        );
        assert_eq!(
            Decomposition::choose(cube(10.0), 0, 3.0, [true; 3]),
            Err(DecompositionError::NoRanks)
        );
    }

    #[test]
    fn every_position_has_one_owner_inside_its_bounds() {
        let b = SimBox::new([6.0, 8.0, 10.0], [true, true, false]);
        let d = Decomposition::choose(b, 12, 1.0, [true; 3]).unwrap();
        assert_eq!(d.ranks(), 12);
        for r in 0..12 {
            assert_eq!(d.rank_at(d.coords(r)), r);
        }
        let mut rng = crate::testing::Uniform::new(1u64);
        let mut next = || rng.next_f64();
        for _ in 0..2000 {
            let p = [6.0 * next(), 8.0 * next(), 10.0 * next()];
            let r = d.owner(p);
            let (lo, hi) = d.bounds(r);
            assert!(
                (0..3).all(|k| lo[k] <= p[k] && p[k] < hi[k]),
                "{p:?} in {r}"
            );
            assert_eq!(d.distance(p, r), 0.0);
        }
        // Wall particles below and above a bounded axis belong to the end subdomains.
        assert_eq!(d.coords(d.owner([1.0, 1.0, -0.5]))[2], 0);
        assert_eq!(d.coords(d.owner([1.0, 1.0, 10.5]))[2], d.grid[2] - 1);
        // Periodic axes wrap.
        assert_eq!(d.owner([-0.1, 1.0, 1.0]), d.owner([5.9, 1.0, 1.0]));
    }

    /// The neighbour-only search finds what a scan of every rank finds.
    #[test]
    fn ghost_ranks_come_from_the_next_subdomains_only() {
        for (b, ranks, w) in [
            (SimBox::new([30.0, 30.0, 30.0], [true; 3]), 27, 4.0),
            (
                SimBox::new([30.0, 20.0, 40.0], [true, true, false]),
                24,
                4.0,
            ),
            (SimBox::new([10.0, 10.0, 10.0], [true; 3]), 8, 4.9),
            // One and two subdomains along periodic axes (slabs, columns): neighbours repeat.
            (SimBox::new([30.0, 30.0, 30.0], [true; 3]), 2, 4.0),
            (SimBox::new([30.0, 30.0, 30.0], [true; 3]), 4, 4.0),
            (SimBox::new([30.0, 30.0, 30.0], [true; 3]), 3, 4.0),
            (SimBox::new([30.0, 30.0, 30.0], [true, true, false]), 2, 4.0),
        ] {
            let d = Decomposition::choose(b, ranks, w, [true; 3]).unwrap();
            let mut rng = crate::testing::Uniform::new(3);
            let mut out = Vec::new();
            for _ in 0..3000 {
                let p = b.wrap(rng.point(b.lengths));
                let owner = d.owner(p);
                d.ghost_ranks(p, owner, &mut out);
                let all: Vec<usize> = (0..d.ranks())
                    .filter(|&r| r != owner && d.distance(p, r) < w)
                    .collect();
                assert_eq!(out, all, "{p:?} in grid {:?}", d.grid);
            }
        }
    }

    /// The ghost rule against its definition: a particle is a ghost of rank r exactly when some
    /// point of r's subdomain lies within the ghost width of one of its periodic images.
    #[test]
    fn ghosts_are_the_particles_within_reach_of_a_subdomain() {
        let b = SimBox::new([6.0, 6.0, 9.0], [true, true, true]);
        let d = Decomposition::choose(b, 6, 1.5, [true; 3]).unwrap();
        let l = b.lengths;
        let mut out = Vec::new();
        let mut rng = crate::testing::Uniform::new(7u64);
        let mut next = || rng.next_f64();
        for _ in 0..500 {
            let p = [6.0 * next(), 6.0 * next(), 9.0 * next()];
            let owner = d.owner(p);
            d.ghost_ranks(p, owner, &mut out);
            for r in (0..d.ranks()).filter(|&r| r != owner) {
                let (lo, hi) = d.bounds(r);
                // Brute force: the nearest point of the box to each of the 27 images.
                let mut best = f64::INFINITY;
                for s in 0..27 {
                    let img = [
                        (s % 3) as f64 - 1.0,
                        ((s / 3) % 3) as f64 - 1.0,
                        (s / 9) as f64 - 1.0,
                    ];
                    let q: [f64; 3] = std::array::from_fn(|k| p[k] + img[k] * l[k]);
                    let d2: f64 = (0..3)
                        .map(|k| (q[k] - q[k].clamp(lo[k], hi[k])).powi(2))
                        .sum();
                    best = best.min(d2.sqrt());
                }
                assert_eq!(out.contains(&r), best < 1.5, "{p:?} rank {r}: {best}");
            }
        }
    }
}
