//! The simulation box: lengths, periodicity, minimum-image and wrapping.

/// An orthorhombic box `[0, L_x) × [0, L_y) × [0, L_z)`, periodic or not along each axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimBox {
    /// Edge lengths.
    pub lengths: [f64; 3],
    /// Periodicity per axis.
    pub periodic: [bool; 3],
}

impl SimBox {
    /// A box with the given lengths and periodicity.
    pub fn new(lengths: [f64; 3], periodic: [bool; 3]) -> Self {
        Self { lengths, periodic }
    }

    /// Box volume.
    pub fn volume(&self) -> f64 {
        self.lengths.iter().product()
    }

    /// Wrap a position into the primary cell along periodic axes.
    pub fn wrap(&self, r: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|k| {
            let (x, l) = (r[k], self.lengths[k]);
            if !self.periodic[k] {
                return x;
            }
            let w = x - l * (x / l).floor();
            // `x − L·floor(x/L)` can round to exactly L for tiny negative x.
            if w >= l { w - l } else { w }
        })
    }

    /// The displacement `a − b` of its nearest periodic image (minimum image convention).
    pub fn min_image(&self, a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|k| {
            let mut d = a[k] - b[k];
            if self.periodic[k] {
                let l = self.lengths[k];
                d -= l * (d / l).round();
            }
            d
        })
    }
}

/// A 3-vector that can be summed and negated (for pair-force reductions).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct V3(pub [f64; 3]);

impl std::ops::AddAssign for V3 {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        self.0[0] += o.0[0];
        self.0[1] += o.0[1];
        self.0[2] += o.0[2];
    }
}

impl std::ops::Neg for V3 {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self([-self.0[0], -self.0[1], -self.0[2]])
    }
}
