//! Neighbour search: a cell list producing a half pair list with explicit periodic images.
//!
//! Apart from physics: this module knows positions, cutoffs and the box, nothing else.
//!
//! A pair (i, j) with i < j (storage indices) is listed once per periodic image of j that lies
//! within `max(cutoff_i, cutoff_j)` of i. The displacement of a listed pair is
//! `r_ij = pos_i − (pos_j + image ∘ L)`. Listing images explicitly makes the search correct for any
//! box at least one cutoff wide along periodic axes — also with one or two cells per side, where a
//! pair can interact through two images at once.
//!
//! Per-particle cutoffs (variable smoothing length) are handled by sizing cells for the largest one.
//! The result does not depend on the thread count: every particle's candidate list is produced
//! independently and concatenated in particle order.

use crate::geometry::SimBox;
use crate::simd::{Lanes, wide};
use rayon::prelude::*;

/// A half pair list with its incidence (particle → pairs) table.
#[derive(Debug, Clone, Default)]
pub struct PairList {
    /// First particle of each pair (storage index, smaller than `j`).
    pub i: Vec<u32>,
    /// Second particle of each pair.
    pub j: Vec<u32>,
    /// Periodic image of `j` used by the pair: r_ij = pos_i − pos_j − image ∘ L.
    pub image: Vec<[i8; 3]>,
    /// For each particle, the pairs it belongs to: in increasing pair order as built, in the
    /// order of the partners' tags after [`PairList::order_by_partner`] (what the simulation
    /// uses).
    pub incidence: Incidence,
}

/// Compressed particle → pair table. Entry `e` of particle `a` encodes pair `e >> 1`, with
/// `e & 1 == 0` when `a` is the pair's `i` and `1` when it is the pair's `j`.
#[derive(Debug, Clone, Default)]
pub struct Incidence {
    offsets: Vec<u32>,
    entries: Vec<u32>,
}

/// Sort the entries of particles `a0..a1` (whose entries start at `base`) by `key`, each
/// particle's on its own, splitting the range in halves across threads. The keys of a particle's
/// entries are computed once into a buffer on the stack (`STACK` entries; a particle with more
/// sorts by recomputing them), so the sort compares plain integers.
fn sort_ranges(
    entries: &mut [u32],
    offsets: &[u32],
    base: u32,
    a0: usize,
    a1: usize,
    key: &(impl Fn(u32) -> (u64, u32) + Sync),
) {
    const LEAF: usize = 512;
    const STACK: usize = 256;
    if a1 - a0 <= LEAF {
        let mut buf = [((0u64, 0u32), 0u32); STACK];
        for a in a0..a1 {
            let (lo, hi) = (
                (offsets[a] - base) as usize,
                (offsets[a + 1] - base) as usize,
            );
            let es = &mut entries[lo..hi];
            if es.len() > STACK {
                es.sort_unstable_by_key(|&e| key(e));
                continue;
            }
            let keyed = &mut buf[..es.len()];
            for (k, &e) in keyed.iter_mut().zip(es.iter()) {
                *k = (key(e), e);
            }
            keyed.sort_unstable();
            for (e, &(_, x)) in es.iter_mut().zip(keyed.iter()) {
                *e = x;
            }
        }
        return;
    }
    let mid = a0 + (a1 - a0) / 2;
    let (left, right) = entries.split_at_mut((offsets[mid] - base) as usize);
    rayon::join(
        || sort_ranges(left, offsets, base, a0, mid, key),
        || sort_ranges(right, offsets, offsets[mid], mid, a1, key),
    );
}

/// An order-preserving code of a periodic image (each component's `i8` order, x first).
fn image_code(s: [i8; 3]) -> u32 {
    s.iter()
        .fold(0u32, |c, &x| (c << 8) | u32::from((x as u8) ^ 0x80))
}

impl Incidence {
    /// Build the table for `n` particles from the pairs' endpoints.
    pub fn build(n: usize, pi: &[u32], pj: &[u32]) -> Self {
        let mut t = Self::default();
        t.rebuild(n, pi, pj, &mut Vec::new());
        t
    }

    /// [`Incidence::build`] into the arrays already held (`fill`: scratch), so that a rebuild
    /// allocates nothing once they are long enough.
    pub fn rebuild(&mut self, n: usize, pi: &[u32], pj: &[u32], fill: &mut Vec<u32>) {
        let offsets = &mut self.offsets;
        resize_reusing(offsets, n + 1, 0);
        offsets.fill(0);
        for (&a, &b) in pi.iter().zip(pj) {
            offsets[a as usize + 1] += 1;
            offsets[b as usize + 1] += 1;
        }
        for k in 0..n {
            offsets[k + 1] += offsets[k];
        }
        fill.clear();
        fill.extend_from_slice(&offsets[..n]);
        let entries = &mut self.entries;
        resize_reusing(entries, offsets[n] as usize, 0);
        for (p, (&a, &b)) in pi.iter().zip(pj).enumerate() {
            let p = p as u32;
            entries[fill[a as usize] as usize] = p << 1;
            fill[a as usize] += 1;
            entries[fill[b as usize] as usize] = (p << 1) | 1;
            fill[b as usize] += 1;
        }
    }

    /// Encoded pair entries of particle `a` (see the type's docs).
    #[inline]
    pub fn of(&self, a: usize) -> &[u32] {
        &self.entries[self.offsets[a] as usize..self.offsets[a + 1] as usize]
    }

    /// Number of pairs particle `a` belongs to.
    pub fn degree(&self, a: usize) -> usize {
        (self.offsets[a + 1] - self.offsets[a]) as usize
    }
}

impl PairList {
    /// Order every particle's incident pairs by (partner's tag, periodic image of the partner as
    /// seen from the particle). Every per-particle sum of the engine walks a particle's incident
    /// pairs, so after this each sum adds its terms in an order fixed by the particles' tags —
    /// not by the storage order, the cell sort, the pair list's order or (later) the subdomain
    /// a rank holds. Together with pair values that depend on their pair alone and change sign
    /// exactly with its orientation, a step is then the same bit for bit for any storage order
    /// (tested in `crates/run/tests/storage_order.rs`). The keys are unique, so the order is
    /// total; the sort runs in parallel over ranges of particles and allocates nothing.
    pub fn order_by_partner(&mut self, tags: &[crate::particles::Tag]) {
        let PairList {
            i,
            j,
            image,
            incidence,
        } = self;
        let n = incidence.offsets.len().saturating_sub(1);
        let key = |e: u32| {
            let p = (e >> 1) as usize;
            if e & 1 == 0 {
                (tags[j[p] as usize], image_code(image[p]))
            } else {
                let s = image[p];
                (tags[i[p] as usize], image_code([-s[0], -s[1], -s[2]]))
            }
        };
        sort_ranges(&mut incidence.entries, &incidence.offsets, 0, 0, n, &key);
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// True if there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// Displacement r_ij of pair `p`.
    #[inline(always)]
    pub fn displacement(&self, p: usize, pos: &[[f64; 3]], sim_box: &SimBox) -> [f64; 3] {
        let (a, b) = (self.i[p] as usize, self.j[p] as usize);
        let s = self.image[p];
        std::array::from_fn(|k| pos[a][k] - pos[b][k] - f64::from(s[k]) * sim_box.lengths[k])
    }
}

/// Image shifts s·L of a box (s ∈ {−1, 0, 1} per axis) as a table, for hot pair loops:
/// [`Shifts::displacement`] gives the same bits as [`PairList::displacement`] (s·L is exact).
#[derive(Debug, Clone, Copy)]
pub struct Shifts([[f64; 4]; 3]);

impl Shifts {
    /// The table of `sim_box`.
    pub fn new(sim_box: &SimBox) -> Self {
        Self(std::array::from_fn(|k| {
            let l = sim_box.lengths[k];
            [-l, 0.0, l, 0.0]
        }))
    }

    /// s_k·L_k.
    #[inline(always)]
    pub fn shift(&self, s: [i8; 3]) -> [f64; 3] {
        std::array::from_fn(|k| self.0[k][(s[k] + 1) as usize & 3])
    }

    /// r = a − b − s∘L.
    #[inline(always)]
    pub fn displacement(&self, a: [f64; 3], b: [f64; 3], s: [i8; 3]) -> [f64; 3] {
        let t = self.shift(s);
        [a[0] - b[0] - t[0], a[1] - b[1] - t[1], a[2] - b[2] - t[2]]
    }
}

/// Errors of the neighbour search.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NeighbourError {
    /// A periodic axis is shorter than the largest cutoff.
    #[error("box length {length} along axis {axis} is shorter than the cutoff {cutoff}")]
    BoxTooSmall {
        /// Axis (0, 1, 2).
        axis: usize,
        /// Box length along it.
        length: f64,
        /// Largest cutoff.
        cutoff: f64,
    },
    /// A cutoff is not positive and finite.
    #[error("cutoff of particle {index} is {cutoff}; it must be positive and finite")]
    BadCutoff {
        /// Storage index.
        index: usize,
        /// The offending value.
        cutoff: f64,
    },
    /// A decomposed run whose largest list cutoff has outgrown the ghost width (a variable h
    /// grew): partners beyond the ghosts would be missed.
    #[error(
        "the largest kernel support + skin ({cutoff:.4}) has grown beyond the ghost width \
         ({width:.4}) of this decomposition, so partners on other ranks would be missed; run on \
         fewer ranks (wider subdomains allow a wider ghost layer) or in one process"
    )]
    GhostWidth {
        /// The largest cutoff now.
        cutoff: f64,
        /// The ghost width.
        width: f64,
    },
    /// More pairs than the list can index ([`MAX_PAIRS`]: the incidence table stores a pair's
    /// index in 31 bits).
    #[error(
        "{pairs} pairs, more than the {MAX_PAIRS} the pair list can index; use fewer particles or a smaller cutoff"
    )]
    TooManyPairs {
        /// Pairs found.
        pairs: usize,
    },
}

/// The most pairs a [`PairList`] holds: [`Incidence`] entries keep the pair index in 31 bits.
pub const MAX_PAIRS: usize = (u32::MAX >> 1) as usize;

/// Cell grid geometry: cells at least half the largest cutoff wide, so that every partner within
/// the cutoff lies within two cells along each axis (a 5³ stencil covers (2.5 rc)³ against the
/// (3 rc)³ of one-cutoff cells, and far less than that in small boxes, where three one-cutoff cells
/// per side would make every particle visit the whole box).
struct Grid {
    n: [usize; 3],
    size: [f64; 3],
}

/// Cells of the stencil on each side along an axis (cells are at least rc / `REACH` wide).
const REACH: i64 = 2;

/// The most cells per particle (plus [`SPARE_CELLS`]) a grid has: a cutoff far below the
/// particle spacing would otherwise ask for more cells than memory holds. Wider cells change no
/// pair: every list is sorted into the canonical (partner, image) order whatever the grid.
const CELLS_PER_PARTICLE: f64 = 8.0;

/// Cells every grid may have whatever the number of particles.
const SPARE_CELLS: f64 = 4096.0;

impl Grid {
    /// Cells at least `rc / REACH` wide, and no more than [`CELLS_PER_PARTICLE`] per particle
    /// (`n` of them) plus [`SPARE_CELLS`].
    fn new(sim_box: &SimBox, rc: f64, n: usize) -> Self {
        let cap = CELLS_PER_PARTICLE * n as f64 + SPARE_CELLS;
        let mut fit: [f64; 3] =
            std::array::from_fn(|k| (sim_box.lengths[k] / (rc / REACH as f64)).floor().max(1.0));
        // Coarsen all axes alike until the grid fits (a few rounds at most: each divides the
        // product by ~ the excess).
        while fit.iter().product::<f64>() > cap {
            let shrink = (fit.iter().product::<f64>() / cap).cbrt().max(1.0 + 1e-9);
            fit = fit.map(|c| (c / shrink).floor().max(1.0));
        }
        let n = fit.map(|c| c as usize);
        let size = std::array::from_fn(|k| sim_box.lengths[k] / n[k] as f64);
        Self { n, size }
    }

    fn coord(&self, r: [f64; 3]) -> [usize; 3] {
        std::array::from_fn(|k| {
            let c = (r[k] / self.size[k]).floor();
            // Clamp: positions on the upper face (or slightly outside a non-periodic box) stay valid.
            if c < 0.0 {
                0
            } else {
                (c as usize).min(self.n[k] - 1)
            }
        })
    }

    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.n[1] + c[1]) * self.n[0] + c[0]
    }
}

/// The cells within [`REACH`] of one cell along one axis: (wrapped cell, image shift) for offsets
/// −REACH..=REACH, in increasing offset; off-box cells of a non-periodic axis are left out.
///
/// A periodic axis has at least two cells (its length is at least the cutoff), so every offset maps
/// to a distinct (cell, image) with the image in {−1, 0, 1}.
#[derive(Clone, Copy)]
struct AxisStencil {
    cells: [(usize, i8); 2 * REACH as usize + 1],
    len: usize,
}

impl AxisStencil {
    fn new(c: usize, nk: usize, periodic: bool) -> Self {
        let nk = nk as i64;
        let mut out = Self {
            cells: [(0, 0); 2 * REACH as usize + 1],
            len: 0,
        };
        for d in -REACH..=REACH {
            let u = c as i64 + d;
            let cell = if periodic {
                (u.rem_euclid(nk) as usize, u.div_euclid(nk) as i8)
            } else if (0..nk).contains(&u) {
                (u as usize, 0)
            } else {
                continue;
            };
            out.cells[out.len] = cell;
            out.len += 1;
        }
        out
    }

    fn iter(&self) -> impl Iterator<Item = &(usize, i8)> {
        self.cells[..self.len].iter()
    }
}

/// The cell list of one build: particles sorted by cell, with their positions and cutoffs in that
/// order.
struct Cells<'a> {
    grid: Grid,
    /// Cell `c` holds `members[start[c]..start[c + 1]]`, in increasing index.
    start: &'a [usize],
    members: &'a [u32],
    cell_pos: &'a [[f64; 3]],
    cell_cut: &'a [f64],
    sim_box: &'a SimBox,
    pos: &'a [[f64; 3]],
    cutoff: &'a [f64],
}

impl Cells<'_> {
    /// The candidate runs of particle `a`: for every (z, y) row of its stencil, the stencil's
    /// cells along x merged into runs of consecutive cells with one image (a run's members are
    /// contiguous in `members`), as (members range, image).
    #[inline(always)]
    fn runs(&self, a: usize, mut run: impl FnMut(std::ops::Range<usize>, [i8; 3])) {
        let grid = &self.grid;
        let ca = grid.coord(self.pos[a]);
        let [sx, sy, sz]: [AxisStencil; 3] =
            std::array::from_fn(|k| AxisStencil::new(ca[k], grid.n[k], self.sim_box.periodic[k]));
        // x runs: [first cell, last cell], image.
        let mut xr = [(0usize, 0usize, 0i8); 2 * REACH as usize + 1];
        let mut nxr = 0;
        for &(cx, ix) in sx.iter() {
            if nxr > 0 && xr[nxr - 1].1 + 1 == cx && xr[nxr - 1].2 == ix {
                xr[nxr - 1].1 = cx;
            } else {
                xr[nxr] = (cx, cx, ix);
                nxr += 1;
            }
        }
        for &(cz, iz) in sz.iter() {
            for &(cy, iy) in sy.iter() {
                let row = grid.index([0, cy, cz]);
                for &(c0, c1, ix) in &xr[..nxr] {
                    run(self.start[row + c0]..self.start[row + c1 + 1], [ix, iy, iz]);
                }
            }
        }
    }

    /// The partners b > a within max(cutoff_a, cutoff_b) of a, appended to `found` as keys
    /// [`pair_key`]`(b, image)`, in cell order.
    #[inline(always)]
    fn visit(&self, a: usize, found: &mut Vec<u64>) {
        let (pa, cut_a) = (self.pos[a], self.cutoff[a]);
        self.runs(a, |range, image| {
            let shift: [f64; 3] =
                std::array::from_fn(|k| f64::from(image[k]) * self.sim_box.lengths[k]);
            for ((&b, pb), &cut_b) in self.members[range.clone()]
                .iter()
                .zip(&self.cell_pos[range.clone()])
                .zip(&self.cell_cut[range])
            {
                let cut = cut_a.max(cut_b);
                let mut r2 = 0.0;
                for k in 0..3 {
                    let d = pa[k] - pb[k] - shift[k];
                    r2 += d * d;
                }
                if (b as usize > a) & (r2 < cut * cut) {
                    found.push(pair_key(b, image));
                }
            }
        });
    }

    /// The number of partners [`Cells::visit`] finds for `a` (branch-free, so that it vectorises).
    #[inline(always)]
    fn count(&self, a: usize) -> usize {
        let (pa, cut_a) = (self.pos[a], self.cutoff[a]);
        let mut count = 0;
        self.runs(a, |range, image| {
            let shift: [f64; 3] =
                std::array::from_fn(|k| f64::from(image[k]) * self.sim_box.lengths[k]);
            for ((&b, pb), &cut_b) in self.members[range.clone()]
                .iter()
                .zip(&self.cell_pos[range.clone()])
                .zip(&self.cell_cut[range])
            {
                let cut = cut_a.max(cut_b);
                let mut r2 = 0.0;
                for k in 0..3 {
                    let d = pa[k] - pb[k] - shift[k];
                    r2 += d * d;
                }
                count += usize::from((b as usize > a) & (r2 < cut * cut));
            }
        });
        count
    }
}

/// (b, image) as one integer whose order is that of the pair (b, then the image's components).
#[inline(always)]
fn pair_key(b: u32, image: [i8; 3]) -> u64 {
    let code = |s: i8| (s + 1) as u64;
    (u64::from(b) << 24) | (code(image[0]) << 16) | (code(image[1]) << 8) | code(image[2])
}

/// The inverse of [`pair_key`].
#[inline(always)]
fn pair_of_key(key: u64) -> (u32, [i8; 3]) {
    let s = |shift: u32| ((key >> shift) & 0xff) as i8 - 1;
    ((key >> 24) as u32, [s(16), s(8), s(0)])
}

/// The partner counts of particles `a0..a0 + out.len()`, as lane work for [`wide`].
struct Count<'a> {
    cells: &'a Cells<'a>,
    a0: usize,
    out: &'a mut [usize],
}

impl Lanes for Count<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        for (k, o) in self.out.iter_mut().enumerate() {
            *o = self.cells.count(self.a0 + k);
        }
    }
}

/// The pairs of particles `a0..a0 + offsets.len()` (their first slots at `offsets`, relative to
/// the first), written in canonical order, as lane work for [`wide`].
struct Fill<'a> {
    cells: &'a Cells<'a>,
    a0: usize,
    offsets: &'a [usize],
    i: &'a mut [u32],
    j: &'a mut [u32],
    image: &'a mut [[i8; 3]],
}

impl Lanes for Fill<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        FOUND.with_borrow_mut(|found| self.fill(found));
    }
}

thread_local! {
    /// The partner keys of one particle during [`Fill`], one buffer per worker thread (it grows
    /// to the largest neighbour count once and is reused by every later build).
    static FOUND: std::cell::RefCell<Vec<u64>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl Fill<'_> {
    #[inline(always)]
    fn fill(self, found: &mut Vec<u64>) {
        let base = self.offsets.first().copied().unwrap_or(0);
        for (k, &off) in self.offsets.iter().enumerate() {
            let a = self.a0 + k;
            found.clear();
            self.cells.visit(a, found);
            // Canonical order (b, then image), independent of the cell layout.
            found.sort_unstable();
            let o = off - base;
            for (q, &key) in found.iter().enumerate() {
                let (b, image) = pair_of_key(key);
                self.i[o + q] = a as u32;
                self.j[o + q] = b;
                self.image[o + q] = image;
            }
        }
    }
}

/// Particles per parallel task of the list build.
const BUILD_CHUNK: usize = 256;

/// Build the half pair list of all pairs closer than `max(cutoff_i, cutoff_j)`.
pub fn build_pairs(
    pos: &[[f64; 3]],
    cutoff: &[f64],
    sim_box: &SimBox,
) -> Result<PairList, NeighbourError> {
    let mut list = PairList::default();
    build_pairs_into(
        &mut list,
        &mut BuildScratch::default(),
        pos,
        cutoff,
        sim_box,
    )?;
    Ok(list)
}

/// The buffers of a list build (cell sort, counts, offsets), kept between builds.
#[derive(Debug, Clone, Default)]
pub struct BuildScratch {
    cell_of: Vec<usize>,
    start: Vec<usize>,
    fill: Vec<usize>,
    members: Vec<u32>,
    cell_pos: Vec<[f64; 3]>,
    cell_cut: Vec<f64>,
    counts: Vec<usize>,
    offsets: Vec<usize>,
    incidence_fill: Vec<u32>,
}

/// Resize `v` to `n` elements (the new ones `value`, the kept ones as they were: callers
/// overwrite them), reusing its allocation; when it must grow past a capacity it already had, it
/// takes 1/8 headroom, so that the small fluctuations of a pair count from one build to the next
/// do not reallocate.
pub fn resize_reusing<T: Clone>(v: &mut Vec<T>, n: usize, value: T) {
    if n > v.capacity() && v.capacity() > 0 {
        v.reserve_exact(n + n / 8 - v.len());
    }
    v.resize(n, value);
}

/// [`build_pairs`] into `list`, reusing its arrays and `scratch` (no allocation once both have
/// grown to the system's size). On an error `list` is left empty.
pub fn build_pairs_into(
    list: &mut PairList,
    scratch: &mut BuildScratch,
    pos: &[[f64; 3]],
    cutoff: &[f64],
    sim_box: &SimBox,
) -> Result<(), NeighbourError> {
    build_pairs_of_owned_into(list, scratch, pos, cutoff, sim_box, pos.len())
}

/// [`build_pairs_into`] listing only the pairs with an endpoint below `owned` (a rank's owned
/// particles, stored first; the pairs between two ghosts are never needed). The pairs listed are
/// those of the full list with `i < owned`, in the same order.
pub fn build_pairs_of_owned_into(
    list: &mut PairList,
    scratch: &mut BuildScratch,
    pos: &[[f64; 3]],
    cutoff: &[f64],
    sim_box: &SimBox,
    owned: usize,
) -> Result<(), NeighbourError> {
    let n = pos.len();
    let owned = owned.min(n);
    list.i.clear();
    list.j.clear();
    list.image.clear();
    let mut rc: f64 = 0.0;
    for (index, &c) in cutoff.iter().enumerate() {
        if !(c > 0.0 && c.is_finite()) {
            list.incidence
                .rebuild(0, &[], &[], &mut scratch.incidence_fill);
            return Err(NeighbourError::BadCutoff { index, cutoff: c });
        }
        rc = rc.max(c);
    }
    if n == 0 {
        list.incidence
            .rebuild(0, &[], &[], &mut scratch.incidence_fill);
        return Ok(());
    }
    for axis in 0..3 {
        if sim_box.periodic[axis] && sim_box.lengths[axis] < rc {
            list.incidence
                .rebuild(0, &[], &[], &mut scratch.incidence_fill);
            return Err(NeighbourError::BoxTooSmall {
                axis,
                length: sim_box.lengths[axis],
                cutoff: rc,
            });
        }
    }
    let grid = Grid::new(sim_box, rc, n);
    let ncell = grid.n.iter().product::<usize>();

    // Counting sort of particles into cells; each cell's particles in increasing index.
    let s = scratch;
    s.cell_of.clear();
    s.cell_of
        .extend(pos.iter().map(|&r| grid.index(grid.coord(r))));
    resize_reusing(&mut s.start, ncell + 1, 0);
    s.start.fill(0);
    for &c in &s.cell_of {
        s.start[c + 1] += 1;
    }
    for c in 0..ncell {
        s.start[c + 1] += s.start[c];
    }
    s.fill.clone_from(&s.start);
    resize_reusing(&mut s.members, n, 0);
    for (i, &c) in s.cell_of.iter().enumerate() {
        s.members[s.fill[c]] = i as u32;
        s.fill[c] += 1;
    }
    // Positions and cutoffs in cell order, so that the candidate loop reads them contiguously.
    s.cell_pos.clear();
    s.cell_pos
        .extend(s.members.iter().map(|&b| pos[b as usize]));
    s.cell_cut.clear();
    s.cell_cut
        .extend(s.members.iter().map(|&b| cutoff[b as usize]));
    let cells = Cells {
        cell_pos: &s.cell_pos,
        cell_cut: &s.cell_cut,
        members: &s.members,
        start: &s.start,
        grid,
        sim_box,
        pos,
        cutoff,
    };
    // Two passes, count then fill, straight into the final arrays: no per-particle vectors, so
    // the peak memory of a build is the list itself (large N).
    resize_reusing(&mut s.counts, owned, 0);
    s.counts
        .par_chunks_mut(BUILD_CHUNK)
        .enumerate()
        .for_each(|(c, out)| {
            wide(Count {
                cells: &cells,
                a0: c * BUILD_CHUNK,
                out,
            })
        });
    s.offsets.clear();
    s.offsets.push(0usize);
    for k in 0..owned {
        let next = s.offsets[k] + s.counts[k];
        s.offsets.push(next);
    }
    let total = s.offsets[owned];
    if total > MAX_PAIRS {
        list.incidence.rebuild(0, &[], &[], &mut s.incidence_fill);
        return Err(NeighbourError::TooManyPairs { pairs: total });
    }
    resize_reusing(&mut list.i, total, 0);
    resize_reusing(&mut list.j, total, 0);
    resize_reusing(&mut list.image, total, [0; 3]);
    // Each chunk of particles fills its own slices of the arrays (split recursively at chunk
    // boundaries, so no task list is allocated).
    fill_chunks(
        &cells,
        &s.offsets,
        0..owned.div_ceil(BUILD_CHUNK),
        owned,
        (&mut list.i, &mut list.j, &mut list.image),
    );
    list.incidence
        .rebuild(n, &list.i, &list.j, &mut s.incidence_fill);
    Ok(())
}

/// Fill the pairs of the particle chunks `chunks` (of [`BUILD_CHUNK`] particles) into `out`, the
/// slices of `i`, `j` and `image` that start at the first chunk's first pair.
fn fill_chunks(
    cells: &Cells<'_>,
    offsets: &[usize],
    chunks: std::ops::Range<usize>,
    n: usize,
    (i, j, image): (&mut [u32], &mut [u32], &mut [[i8; 3]]),
) {
    if chunks.is_empty() {
        return;
    }
    if chunks.len() == 1 {
        let a0 = chunks.start * BUILD_CHUNK;
        let a1 = (a0 + BUILD_CHUNK).min(n);
        wide(Fill {
            cells,
            a0,
            offsets: &offsets[a0..a1],
            i,
            j,
            image,
        });
        return;
    }
    let mid = chunks.start + chunks.len() / 2;
    let len = offsets[mid * BUILD_CHUNK] - offsets[chunks.start * BUILD_CHUNK];
    let (il, ir) = i.split_at_mut(len);
    let (jl, jr) = j.split_at_mut(len);
    let (sl, sr) = image.split_at_mut(len);
    rayon::join(
        || fill_chunks(cells, offsets, chunks.start..mid, n, (il, jl, sl)),
        || fill_chunks(cells, offsets, mid..chunks.end, n, (ir, jr, sr)),
    );
}

/// Reference O(N²) search over all images in {−1, 0, 1}³ (periodic axes), for tests.
pub fn brute_force_pairs(
    pos: &[[f64; 3]],
    cutoff: &[f64],
    sim_box: &SimBox,
) -> Vec<(u32, u32, [i8; 3])> {
    let mut out = Vec::new();
    let range = |k: usize| {
        if sim_box.periodic[k] {
            -1i8..=1
        } else {
            0i8..=0
        }
    };
    for a in 0..pos.len() {
        for b in a + 1..pos.len() {
            let cut = cutoff[a].max(cutoff[b]);
            for iz in range(2) {
                for iy in range(1) {
                    for ix in range(0) {
                        let image = [ix, iy, iz];
                        let r2: f64 = (0..3)
                            .map(|k| {
                                let d = pos[a][k]
                                    - pos[b][k]
                                    - f64::from(image[k]) * sim_box.lengths[k];
                                d * d
                            })
                            .sum();
                        if r2 < cut * cut {
                            out.push((a as u32, b as u32, image));
                        }
                    }
                }
            }
        }
    }
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn as_sorted(list: &PairList) -> Vec<(u32, u32, [i8; 3])> {
        let mut v: Vec<_> = (0..list.len())
            .map(|p| (list.i[p], list.j[p], list.image[p]))
            .collect();
        v.sort_unstable();
        v
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Cell list equals brute force for random boxes (down to one cutoff wide, i.e. one cell
        /// per side), random periodicity and per-particle cutoffs.
        #[test]
        fn cell_list_matches_brute_force(
            n in 0usize..60,
            lengths in prop::array::uniform3(1.0f64..4.0),
            periodic in prop::array::uniform3(any::<bool>()),
            seed in any::<u64>(),
        ) {
            let sim_box = SimBox::new(lengths, periodic);
            let min_len = lengths.iter().cloned().fold(f64::INFINITY, f64::min);
            // Deterministic pseudo-random positions and cutoffs from the seed.
            let mut rng = crate::testing::Uniform::new(seed);
            let mut next = || rng.next_f64();
            let pos: Vec<[f64; 3]> = (0..n).map(|_| [next() * lengths[0], next() * lengths[1], next() * lengths[2]]).collect();
            let cutoff: Vec<f64> = (0..n).map(|_| min_len * (0.2 + 0.8 * next())).collect();
            let list = build_pairs(&pos, &cutoff, &sim_box).unwrap();
            prop_assert_eq!(as_sorted(&list), brute_force_pairs(&pos, &cutoff, &sim_box));
            // Incidence lists each pair exactly twice, once per end.
            let mut seen = vec![0u8; list.len()];
            for a in 0..n {
                for &e in list.incidence.of(a) {
                    let p = (e >> 1) as usize;
                    let end = if e & 1 == 0 { list.i[p] } else { list.j[p] };
                    prop_assert_eq!(end as usize, a);
                    seen[p] += 1;
                }
            }
            prop_assert!(seen.iter().all(|&c| c == 2));
        }
    }

    /// The list of the first `owned` particles is the full list's pairs with `i < owned`, in the
    /// same order, and its incidence table has every particle (ghosts included) with those pairs.
    #[test]
    fn a_list_of_owned_particles_is_the_full_list_without_ghost_pairs() {
        let b = SimBox::new([7.0, 6.0, 8.0], [true, false, true]);
        let mut rng = crate::testing::Uniform::new(5u64);
        let mut next = || rng.next_f64();
        let pos: Vec<[f64; 3]> = (0..400)
            .map(|_| [7.0 * next(), 6.0 * next(), 8.0 * next()])
            .collect();
        let cut = vec![1.5; pos.len()];
        let full = build_pairs(&pos, &cut, &b).unwrap();
        for owned in [0, 1, 150, 399, 400] {
            let mut part = PairList::default();
            build_pairs_of_owned_into(
                &mut part,
                &mut BuildScratch::default(),
                &pos,
                &cut,
                &b,
                owned,
            )
            .unwrap();
            let want: Vec<_> = (0..full.len())
                .filter(|&p| (full.i[p] as usize) < owned)
                .map(|p| (full.i[p], full.j[p], full.image[p]))
                .collect();
            let got: Vec<_> = (0..part.len())
                .map(|p| (part.i[p], part.j[p], part.image[p]))
                .collect();
            assert_eq!(got, want, "owned = {owned}");
            let degree: usize = (0..pos.len()).map(|a| part.incidence.degree(a)).sum();
            assert_eq!(degree, 2 * part.len());
        }
    }

    #[test]
    fn tiny_periodic_box_lists_both_images() {
        // Box of 1.5 cutoffs: two particles 0.7 apart along x interact directly and through the
        // image at distance 0.8.
        let sim_box = SimBox::new([1.5, 5.0, 5.0], [true, false, false]);
        let pos = vec![[0.1, 1.0, 1.0], [0.8, 1.0, 1.0]];
        let list = build_pairs(&pos, &[1.0, 1.0], &sim_box).unwrap();
        assert_eq!(list.len(), 2);
    }

    /// A cutoff far below the box (here 10⁻⁹ of it, or 10 in a box of 10⁴ with a handful of
    /// particles) would ask for ~10²⁷ (or 8×10⁹) cells; the grid is capped at 8 per particle
    /// plus 4096, and the capped grid lists exactly the brute-force pairs.
    #[test]
    fn a_cutoff_far_below_the_box_gets_a_capped_grid_and_the_same_pairs() {
        let sim_box = SimBox::new([50.0; 3], [true; 3]);
        let pos: Vec<[f64; 3]> = (0..27)
            .map(|k| {
                let c = |d: usize| 5.0 + 15.0 * ((k / d) % 3) as f64;
                [c(1), c(3), c(9)]
            })
            .collect();
        let list = build_pairs(&pos, &vec![2e-9; pos.len()], &sim_box).unwrap();
        assert_eq!(list.len(), 0);
        let grid = Grid::new(&sim_box, 2e-9, pos.len());
        assert!(
            grid.n.iter().product::<usize>() <= 8 * 27 + 4096,
            "{:?}",
            grid.n
        );
        let big = SimBox::new([1e4; 3], [true, true, false]);
        let mut rng = crate::testing::Uniform::new(11u64);
        let mut next = || rng.next_f64();
        let pos: Vec<[f64; 3]> = (0..40)
            .map(|_| [30.0 * next(), 30.0 * next(), 1e4 * next() * 0.003])
            .collect();
        let cut = vec![10.0; pos.len()];
        let grid = Grid::new(&big, 10.0, pos.len());
        assert!(
            grid.n.iter().product::<usize>() <= 8 * 40 + 4096,
            "{:?}",
            grid.n
        );
        assert!(grid.size.iter().all(|&w| w >= 10.0 / REACH as f64));
        let list = build_pairs(&pos, &cut, &big).unwrap();
        assert!(list.len() > 10);
        assert_eq!(as_sorted(&list), brute_force_pairs(&pos, &cut, &big));
    }

    #[test]
    fn box_shorter_than_cutoff_is_an_error() {
        let sim_box = SimBox::new([1.0, 5.0, 5.0], [true; 3]);
        let e = build_pairs(&[[0.5, 1.0, 1.0]], &[2.0], &sim_box).unwrap_err();
        assert!(matches!(e, NeighbourError::BoxTooSmall { axis: 0, .. }));
    }
}
