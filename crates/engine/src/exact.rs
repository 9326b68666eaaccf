//! Sums whose value does not depend on the order of their terms: each term is rounded once to a
//! fixed grid of 2⁻⁸⁰ and the grid points are added as integers, which is associative. A
//! decomposed run adds such sums on each rank and then over the ranks, and gets the bits of the
//! one-process sum (used for the solute that enters through the walls, a diagnostic whose terms
//! are spread over the ranks that own the fluid ends of the wall pairs).
//!
//! A [`Tally`] is many such sums and integer counts side by side, reduced over the ranks in one
//! message: what the runner's statistics (φ moments and histograms, the thermo log, profiles) are
//! summed into on each rank, so that a decomposed run reduces a few numbers per sample instead
//! of gathering its particles, and gets the one-process bits.
//!
//! Range and resolution: |Σ| < 2⁴⁷ ≈ 1.4 × 10¹⁴, each term rounded to 8.3 × 10⁻²⁵. A sum that
//! leaves the range saturates, and its [`FixedSum::value`] is then ±∞ (never a wrong finite
//! number).

/// A fixed-point sum (see the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FixedSum(i128);

/// Grid points per unit: 2⁸⁰.
const SCALE: f64 = (1u128 << 80) as f64;

impl FixedSum {
    /// Add `x` (rounded to the grid; a NaN adds nothing, ±∞ saturates).
    pub fn add(&mut self, x: f64) {
        self.0 = self.0.saturating_add((x * SCALE).round() as i128);
    }

    /// The sum of two partial sums.
    pub fn merge(self, other: Self) -> Self {
        Self(self.0.saturating_add(other.0))
    }

    /// The grid integer (what ranks exchange).
    pub fn raw(self) -> i128 {
        self.0
    }

    /// The partial sum of grid integer `raw`.
    pub fn from_raw(raw: i128) -> Self {
        Self(raw)
    }

    /// The value (±∞ if the sum left the range and saturated).
    pub fn value(self) -> f64 {
        match self.0 {
            i128::MAX => f64::INFINITY,
            i128::MIN => f64::NEG_INFINITY,
            raw => raw as f64 / SCALE,
        }
    }
}

/// Fixed-point sums ([`FixedSum`]) and integer counts, in slots that every rank lays out the
/// same way; [`crate::comm::Comm::sum_tally`] adds the slots over the ranks. The value of each
/// slot does not depend on the order of its terms nor on how they were split over ranks.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Tally {
    /// The sums.
    pub sums: Vec<FixedSum>,
    /// The counts.
    pub counts: Vec<u64>,
}

impl Tally {
    /// An empty tally (no slots).
    pub fn new() -> Self {
        Self::default()
    }

    /// Open `n` more sum slots (zero) and return the index of the first.
    pub fn open_sums(&mut self, n: usize) -> usize {
        let first = self.sums.len();
        self.sums.resize(first + n, FixedSum::default());
        first
    }

    /// Open `n` more count slots (zero) and return the index of the first.
    pub fn open_counts(&mut self, n: usize) -> usize {
        let first = self.counts.len();
        self.counts.resize(first + n, 0);
        first
    }

    /// Slot-wise sum with `other` (laid out the same way).
    pub fn merge(&mut self, other: &Tally) {
        assert_eq!(
            (self.sums.len(), self.counts.len()),
            (other.sums.len(), other.counts.len()),
            "tallies of different layouts"
        );
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            *a = a.merge(*b);
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
    }

    /// The slots as bytes (what ranks exchange): sums then counts, little-endian.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 * self.sums.len() + 8 * self.counts.len());
        for s in &self.sums {
            out.extend_from_slice(&s.raw().to_le_bytes());
        }
        for c in &self.counts {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out
    }

    /// The tally of `bytes` from [`Tally::to_bytes`], laid out like `self` (`None`: the length
    /// does not fit that layout).
    pub fn from_bytes_like(&self, bytes: &[u8]) -> Option<Tally> {
        let (ns, nc) = (self.sums.len(), self.counts.len());
        if bytes.len() != 16 * ns + 8 * nc {
            return None;
        }
        let (s, c) = bytes.split_at(16 * ns);
        Some(Tally {
            sums: s
                .chunks_exact(16)
                .map(|b| FixedSum::from_raw(i128::from_le_bytes(b.try_into().expect("16 bytes"))))
                .collect(),
            counts: c
                .chunks_exact(8)
                .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
                .collect(),
        })
    }
}

/// Reading a reduced [`Tally`] back in the order its slots were opened.
#[derive(Debug)]
pub struct TallyReader<'t> {
    tally: &'t Tally,
    sum: usize,
    count: usize,
}

impl<'t> TallyReader<'t> {
    /// A reader at the first slots of `tally`.
    pub fn new(tally: &'t Tally) -> Self {
        Self {
            tally,
            sum: 0,
            count: 0,
        }
    }

    /// The value of the next sum slot.
    pub fn sum(&mut self) -> f64 {
        let v = self.tally.sums[self.sum].value();
        self.sum += 1;
        v
    }

    /// The next count slot.
    pub fn count(&mut self) -> u64 {
        let v = self.tally.counts[self.count];
        self.count += 1;
        v
    }

    /// The next `n` count slots.
    pub fn counts(&mut self, n: usize) -> &'t [u64] {
        let v = &self.tally.counts[self.count..self.count + n];
        self.count += n;
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same terms in any order, or split into partial sums in any way, give the same bits; the
    /// value is the float sum to the grid's resolution.
    #[test]
    fn the_sum_does_not_depend_on_the_order_or_the_split() {
        let mut rng = crate::testing::Uniform::new(3);
        let terms: Vec<f64> = (0..1000)
            .map(|_| (rng.next_f64() - 0.5) * 10f64.powi((rng.next_f64() * 12.0) as i32 - 6))
            .collect();
        let sum = |xs: &[f64]| {
            let mut s = FixedSum::default();
            xs.iter().for_each(|&x| s.add(x));
            s
        };
        let forward = sum(&terms);
        let mut reversed = terms.clone();
        reversed.reverse();
        assert_eq!(sum(&reversed), forward);
        let (a, b) = terms.split_at(377);
        assert_eq!(sum(b).merge(sum(a)), forward);
        let float: f64 = terms.iter().sum();
        let scale: f64 = terms.iter().map(|x| x.abs()).sum();
        assert!(
            (forward.value() - float).abs() <= 1e-15 * scale,
            "{} vs {float}",
            forward.value()
        );
        assert_eq!(FixedSum::from_raw(forward.raw()), forward);
    }

    /// A tally goes through its bytes unchanged, refuses bytes of another layout, merges slot by
    /// slot, and reads back in the order the slots were opened.
    #[test]
    fn a_tally_round_trips_merges_and_reads_in_order() {
        let mut a = Tally::new();
        assert_eq!(a.open_sums(2), 0);
        assert_eq!(a.open_counts(3), 0);
        assert_eq!(a.open_sums(1), 2);
        a.sums[0].add(0.5);
        a.sums[1].add(-2.25);
        a.sums[2].add(1e-20);
        a.counts[1] = 7;
        let bytes = a.to_bytes();
        assert_eq!(a.from_bytes_like(&bytes), Some(a.clone()));
        assert_eq!(a.from_bytes_like(&bytes[1..]), None);
        let mut b = a.clone();
        b.merge(&a);
        let mut r = TallyReader::new(&b);
        assert_eq!((r.sum(), r.sum()), (1.0, -4.5));
        assert_eq!(r.counts(2), &[0, 14]);
        assert_eq!(r.count(), 0);
        assert!((r.sum() - 2e-20).abs() < 1e-24);
    }

    /// A sum beyond the range saturates and reads as infinite, never as a wrong finite value.
    #[test]
    fn a_sum_out_of_range_reads_as_infinite() {
        let mut s = FixedSum::default();
        for _ in 0..3 {
            s.add(1e14);
        }
        assert_eq!(s.value(), f64::INFINITY);
        let mut s = FixedSum::default();
        s.add(-1e15);
        assert_eq!(s.value(), f64::NEG_INFINITY);
    }
}
