//! Sums whose value does not depend on the order of their terms: each term is rounded once to a
//! fixed grid of 2⁻⁸⁰ and the grid points are added as integers, which is associative. A
//! decomposed run adds such sums on each rank and then over the ranks, and gets the bits of the
//! one-process sum (used for the solute that enters through the walls, a diagnostic whose terms
//! are spread over the ranks that own the fluid ends of the wall pairs).
//!
//! Range and resolution: |Σ| < 2⁴⁷ ≈ 1.4 × 10¹⁴, each term rounded to 8.3 × 10⁻²⁵.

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

    /// The value.
    pub fn value(self) -> f64 {
        self.0 as f64 / SCALE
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
}
