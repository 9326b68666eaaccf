//! Smoothing kernels W(r, h) and F(r, h) = −W′(r)/r (MODEL §1, Eq. (4)).
//!
//! Every kernel here has **support radius 2h**, so `smoothing_length` means the same thing for all
//! of them and the neighbour search needs only `support(h)`. For Lucy and Wendland C2 the usual
//! cutoff H is therefore H = 2h (LAMMPS's SDPD `h` is this H).
//!
//! F is the quantity that enters every pair force and flux: ∇_i W_ij = −F_ij r_ij. All three F are
//! finite at r = 0.

use std::f64::consts::PI;

/// Which kernel.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum KernelKind {
    /// M4 cubic spline, Eq. (4) (default).
    #[default]
    CubicSpline,
    /// Lucy quartic, W = 105/(16πH³)(1+3s)(1−s)³, s = r/H, H = 2h.
    Lucy,
    /// Wendland C2, W = 21/(2πH³)(1−s)⁴(1+4s), s = r/H, H = 2h.
    WendlandC2,
}

impl KernelKind {
    /// All kernels, for tests and help texts.
    pub const ALL: [KernelKind; 3] = [Self::CubicSpline, Self::Lucy, Self::WendlandC2];

    /// Support radius: W(r, h) = 0 for r ≥ support(h) = 2h.
    #[inline]
    pub fn support(self, h: f64) -> f64 {
        2.0 * h
    }

    /// Kernel value W(r, h) (MODEL §1).
    #[inline]
    pub fn w(self, r: f64, h: f64) -> f64 {
        match self {
            Self::CubicSpline => cubic_w(r, h),
            Self::Lucy => {
                let big_h = 2.0 * h;
                let s = r / big_h;
                if s < 1.0 {
                    let t = 1.0 - s;
                    105.0 / (16.0 * PI * big_h * big_h * big_h) * (1.0 + 3.0 * s) * t * t * t
                } else {
                    0.0
                }
            }
            Self::WendlandC2 => {
                let big_h = 2.0 * h;
                let s = r / big_h;
                if s < 1.0 {
                    let t = 1.0 - s;
                    21.0 / (2.0 * PI * big_h * big_h * big_h) * t * t * t * t * (1.0 + 4.0 * s)
                } else {
                    0.0
                }
            }
        }
    }

    /// F(r, h) = −W′(r)/r ≥ 0 (MODEL §1), so that ∇_i W_ij = −F_ij r_ij.
    #[inline]
    pub fn f(self, r: f64, h: f64) -> f64 {
        match self {
            Self::CubicSpline => cubic_f(r, h),
            Self::Lucy => {
                let big_h = 2.0 * h;
                let s = r / big_h;
                if s < 1.0 {
                    let t = 1.0 - s;
                    let h2 = big_h * big_h;
                    315.0 / (4.0 * PI * h2 * h2 * big_h) * t * t
                } else {
                    0.0
                }
            }
            Self::WendlandC2 => {
                let big_h = 2.0 * h;
                let s = r / big_h;
                if s < 1.0 {
                    let t = 1.0 - s;
                    let h2 = big_h * big_h;
                    210.0 / (PI * h2 * h2 * big_h) * t * t * t
                } else {
                    0.0
                }
            }
        }
    }

    /// The kernel at one smoothing length with its normalisations evaluated once
    /// ([`Prepared::w`] and [`Prepared::f`] give the same bits as [`KernelKind::w`] and
    /// [`KernelKind::f`] at that h).
    #[inline]
    pub fn prepared(self, h: f64) -> Prepared {
        let (norm_w, norm_f) = match self {
            Self::CubicSpline => {
                let h2 = h * h;
                (1.0 / (PI * h * h * h), 1.0 / (PI * h2 * h2 * h))
            }
            Self::Lucy => {
                let big_h = 2.0 * h;
                let h2 = big_h * big_h;
                (
                    105.0 / (16.0 * PI * big_h * big_h * big_h),
                    315.0 / (4.0 * PI * h2 * h2 * big_h),
                )
            }
            Self::WendlandC2 => {
                let big_h = 2.0 * h;
                let h2 = big_h * big_h;
                (
                    21.0 / (2.0 * PI * big_h * big_h * big_h),
                    210.0 / (PI * h2 * h2 * big_h),
                )
            }
        };
        let support = self.support(h);
        Prepared {
            kind: self,
            h,
            scale: match self {
                Self::CubicSpline => h,
                Self::Lucy | Self::WendlandC2 => 2.0 * h,
            },
            norm_w,
            norm_f,
            support2: support * support,
            inv_scale: 1.0
                / match self {
                    Self::CubicSpline => h,
                    Self::Lucy | Self::WendlandC2 => 2.0 * h,
                },
        }
    }

    /// ∂W(r, h)/∂h at fixed r, the smoothing-length derivative of the grad-h force
    /// (`grad_h`). Every kernel has the form W = h⁻³ w(r/h), so ∂W/∂h = (r²F − 3W)/h; written out
    /// per kernel (two divisions instead of five):
    /// - cubic spline, q = r/h: (π h⁴)⁻¹ × (−3 + 7.5q² − 4.5q³) for q < 1, 1.5(2 − q)²(q − 1)
    ///   for 1 ≤ q < 2;
    /// - Lucy, s = r/2h: 315 (1 − s)²(7s² − 2s − 1) / (16π (2h)³ h);
    /// - Wendland C2, s = r/2h: (1 − s)³(336s² − 94.5s − 31.5) / (π (2h)³ h).
    #[inline]
    pub fn dw_dh(self, r: f64, h: f64) -> f64 {
        match self {
            Self::CubicSpline => cubic_dw_dh(r, h),
            Self::Lucy => {
                let big_h = 2.0 * h;
                let s = r / big_h;
                if s < 1.0 {
                    let t = 1.0 - s;
                    315.0 / (16.0 * PI * big_h * big_h * big_h * h)
                        * t
                        * t
                        * (s * (7.0 * s - 2.0) - 1.0)
                } else {
                    0.0
                }
            }
            Self::WendlandC2 => {
                let big_h = 2.0 * h;
                let s = r / big_h;
                if s < 1.0 {
                    let t = 1.0 - s;
                    1.0 / (PI * big_h * big_h * big_h * h)
                        * t
                        * t
                        * t
                        * (s * (336.0 * s - 94.5) - 31.5)
                } else {
                    0.0
                }
            }
        }
    }

    /// [`KernelKind::w`] of every lane, each at its own h (the same bits; the cubic spline's
    /// pieces are selected, not branched to, so that the loop vectorises).
    #[inline(always)]
    pub fn w_lanes<const L: usize>(self, r: &[f64; L], h: &[f64; L]) -> [f64; L] {
        self.lanes(r, h, cubic_w, Self::w)
    }

    /// [`KernelKind::f`] of every lane, each at its own h (the same bits).
    #[inline(always)]
    pub fn f_lanes<const L: usize>(self, r: &[f64; L], h: &[f64; L]) -> [f64; L] {
        self.lanes(r, h, cubic_f, Self::f)
    }

    /// [`KernelKind::dw_dh`] of every lane, each at its own h (the same bits).
    #[inline(always)]
    pub fn dw_dh_lanes<const L: usize>(self, r: &[f64; L], h: &[f64; L]) -> [f64; L] {
        self.lanes(r, h, cubic_dw_dh, Self::dw_dh)
    }

    /// `cubic` (the cubic spline's branch-free form) or `any` (every kernel) on every lane.
    #[inline(always)]
    fn lanes<const L: usize>(
        self,
        r: &[f64; L],
        h: &[f64; L],
        cubic: impl Fn(f64, f64) -> f64,
        any: impl Fn(Self, f64, f64) -> f64,
    ) -> [f64; L] {
        let mut out = [0.0; L];
        match self {
            Self::CubicSpline => {
                for l in 0..L {
                    out[l] = cubic(r[l], h[l]);
                }
            }
            Self::Lucy | Self::WendlandC2 => {
                for l in 0..L {
                    out[l] = any(self, r[l], h[l]);
                }
            }
        }
        out
    }

    /// The name used in configuration files.
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// A kernel at a fixed smoothing length, normalisations precomputed (hot loops with uniform h).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prepared {
    kind: KernelKind,
    /// The smoothing length.
    pub h: f64,
    /// h (cubic spline) or H = 2h (Lucy, Wendland C2): the divisor of r in the kernel's argument.
    scale: f64,
    norm_w: f64,
    norm_f: f64,
    /// Squared support (2h)².
    pub support2: f64,
    /// 1/scale.
    inv_scale: f64,
}

impl Prepared {
    /// W(r, h), bit-identical to [`KernelKind::w`].
    #[inline]
    pub fn w(&self, r: f64) -> f64 {
        let s = r / self.scale;
        match self.kind {
            KernelKind::CubicSpline => {
                let q = s;
                if q < 1.0 {
                    self.norm_w * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    self.norm_w * 0.25 * t * t * t
                } else {
                    0.0
                }
            }
            KernelKind::Lucy => {
                if s < 1.0 {
                    let t = 1.0 - s;
                    self.norm_w * (1.0 + 3.0 * s) * t * t * t
                } else {
                    0.0
                }
            }
            KernelKind::WendlandC2 => {
                if s < 1.0 {
                    let t = 1.0 - s;
                    self.norm_w * t * t * t * t * (1.0 + 4.0 * s)
                } else {
                    0.0
                }
            }
        }
    }

    /// [`Prepared::w`] of `L` distances at once, the same bits lane by lane (each piece evaluated,
    /// one selected, so that the loop vectorises).
    #[inline(always)]
    pub fn w_lanes<const L: usize>(&self, r: &[f64; L]) -> [f64; L] {
        let mut out = [0.0; L];
        match self.kind {
            KernelKind::CubicSpline => {
                for l in 0..L {
                    let q = r[l] / self.scale;
                    let inner = self.norm_w * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
                    let t = 2.0 - q;
                    let outer = self.norm_w * 0.25 * t * t * t;
                    out[l] = if q < 1.0 {
                        inner
                    } else if q < 2.0 {
                        outer
                    } else {
                        0.0
                    };
                }
            }
            KernelKind::Lucy | KernelKind::WendlandC2 => {
                for l in 0..L {
                    out[l] = self.w(r[l]);
                }
            }
        }
        out
    }

    /// [`Prepared::f_recip`] of `L` distances at once, the same bits lane by lane. For the cubic
    /// spline both pieces are evaluated and one is selected (no branch), so that the loop
    /// vectorises.
    #[inline(always)]
    pub fn f_recip_lanes<const L: usize>(&self, r: &[f64; L], inv_r: &[f64; L]) -> [f64; L] {
        let mut out = [0.0; L];
        match self.kind {
            KernelKind::CubicSpline => {
                for l in 0..L {
                    let s = r[l] * self.inv_scale;
                    let inner = self.norm_f * (3.0 - 2.25 * s);
                    let t = 2.0 - s;
                    let outer = self.norm_f * 0.75 * t * t * (self.scale * inv_r[l]);
                    out[l] = if s < 1.0 {
                        inner
                    } else if s < 2.0 {
                        outer
                    } else {
                        0.0
                    };
                }
            }
            KernelKind::Lucy | KernelKind::WendlandC2 => {
                for l in 0..L {
                    out[l] = self.f_recip(r[l], inv_r[l]);
                }
            }
        }
        out
    }

    /// F(r, h) = −W′(r)/r given `inv_r` = 1/r, without divisions (rounding differs from
    /// [`Prepared::f`] in the last bits).
    #[inline]
    pub fn f_recip(&self, r: f64, inv_r: f64) -> f64 {
        let s = r * self.inv_scale;
        match self.kind {
            KernelKind::CubicSpline => {
                if s < 1.0 {
                    self.norm_f * (3.0 - 2.25 * s)
                } else if s < 2.0 {
                    let t = 2.0 - s;
                    self.norm_f * 0.75 * t * t * (self.scale * inv_r)
                } else {
                    0.0
                }
            }
            KernelKind::Lucy => {
                if s < 1.0 {
                    let t = 1.0 - s;
                    self.norm_f * t * t
                } else {
                    0.0
                }
            }
            KernelKind::WendlandC2 => {
                if s < 1.0 {
                    let t = 1.0 - s;
                    self.norm_f * t * t * t
                } else {
                    0.0
                }
            }
        }
    }

    /// F(r, h) = −W′(r)/r, bit-identical to [`KernelKind::f`].
    #[inline]
    pub fn f(&self, r: f64) -> f64 {
        let s = r / self.scale;
        match self.kind {
            KernelKind::CubicSpline => {
                let q = s;
                if q < 1.0 {
                    self.norm_f * (3.0 - 2.25 * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    self.norm_f * 0.75 * t * t / q
                } else {
                    0.0
                }
            }
            KernelKind::Lucy => {
                if s < 1.0 {
                    let t = 1.0 - s;
                    self.norm_f * t * t
                } else {
                    0.0
                }
            }
            KernelKind::WendlandC2 => {
                if s < 1.0 {
                    let t = 1.0 - s;
                    self.norm_f * t * t * t
                } else {
                    0.0
                }
            }
        }
    }
}

/// The cubic spline's piece at q = r/h: `inner` for q < 1, `outer` for 1 ≤ q < 2, 0 beyond (a
/// select of values computed either way, so that a lane loop of it vectorises).
#[inline(always)]
fn cubic_piece(q: f64, inner: f64, outer: f64) -> f64 {
    if q < 1.0 {
        inner
    } else if q < 2.0 {
        outer
    } else {
        0.0
    }
}

/// The cubic spline's W(r, h) (MODEL §1), both pieces computed and one selected (the same
/// value as a branch to it: every piece is the same expression either way).
#[inline(always)]
fn cubic_w(r: f64, h: f64) -> f64 {
    let q = r / h;
    let norm = 1.0 / (PI * h * h * h);
    let inner = norm * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    let t = 2.0 - q;
    let outer = norm * 0.25 * t * t * t;
    cubic_piece(q, inner, outer)
}

/// The cubic spline's F(r, h) = −W′/r (MODEL §1), branch-free as [`cubic_w`] (at r = 0 the
/// unused outer piece is infinite and not selected).
#[inline(always)]
fn cubic_f(r: f64, h: f64) -> f64 {
    let q = r / h;
    let h2 = h * h;
    let norm = 1.0 / (PI * h2 * h2 * h);
    let inner = norm * (3.0 - 2.25 * q);
    let t = 2.0 - q;
    let outer = norm * 0.75 * t * t / q;
    cubic_piece(q, inner, outer)
}

/// The cubic spline's ∂W/∂h at fixed r ([`KernelKind::dw_dh`]), branch-free as [`cubic_w`].
#[inline(always)]
fn cubic_dw_dh(r: f64, h: f64) -> f64 {
    let q = r / h;
    let h2 = h * h;
    let norm = 1.0 / (PI * h2 * h2);
    let inner = norm * (-3.0 + q * q * (7.5 - 4.5 * q));
    let t = 2.0 - q;
    let outer = norm * 1.5 * t * t * (q - 1.0);
    cubic_piece(q, inner, outer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_kernels_give_the_scalar_bits() {
        // Per-lane h, r across both pieces, their joins and beyond the support, r = 0.
        let mut r = [0.0; 16];
        let mut h = [0.0; 16];
        for l in 0..16 {
            h[l] = [3.0, 4.5, 6.0, 7.5][l % 4];
            r[l] = [0.0, 0.3, 1.0, 1.7, 2.0, 2.6, 3.9, 4.0][l % 8] * h[l];
        }
        for kernel in KernelKind::ALL {
            let (w, f, d) = (
                kernel.w_lanes(&r, &h),
                kernel.f_lanes(&r, &h),
                kernel.dw_dh_lanes(&r, &h),
            );
            for l in 0..16 {
                assert_eq!(
                    w[l].to_bits(),
                    kernel.w(r[l], h[l]).to_bits(),
                    "{kernel:?} w lane {l}"
                );
                assert_eq!(
                    f[l].to_bits(),
                    kernel.f(r[l], h[l]).to_bits(),
                    "{kernel:?} f lane {l}"
                );
                assert_eq!(
                    d[l].to_bits(),
                    kernel.dw_dh(r[l], h[l]).to_bits(),
                    "{kernel:?} dW/dh lane {l}"
                );
            }
        }
    }

    #[test]
    fn division_free_f_matches_f() {
        for k in KernelKind::ALL {
            for h in [0.7, 1.0, 6.0] {
                let p = k.prepared(h);
                // Near the support F vanishes like (2 − q)², so compare on the scale of F(0).
                let scale = k.f(0.0, h);
                for i in 1..=300 {
                    let r = i as f64 * 2.0 * h / 300.0 - 1e-9;
                    let (a, b) = (p.f_recip(r, 1.0 / r), k.f(r, h));
                    assert!(
                        (a - b).abs() <= 1e-14 * scale,
                        "{k:?} h={h} r={r}: {a} vs {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn prepared_kernels_give_the_same_bits() {
        for k in KernelKind::ALL {
            for h in [0.7, 1.0, 1.3, 6.0, 7.37] {
                let p = k.prepared(h);
                for i in 0..=300 {
                    let r = i as f64 * 2.1 * h / 300.0 + 1e-3 * (i % 7) as f64;
                    assert_eq!(p.w(r).to_bits(), k.w(r, h).to_bits(), "{k:?} w h={h} r={r}");
                    assert_eq!(p.f(r).to_bits(), k.f(r, h).to_bits(), "{k:?} f h={h} r={r}");
                }
            }
        }
    }

    /// ∫_0^R g(r) 4πr² dr by composite Simpson with n (even) intervals.
    fn radial_integral(g: impl Fn(f64) -> f64, big_r: f64, n: usize) -> f64 {
        let dr = big_r / n as f64;
        let mut s = 0.0;
        for k in 0..=n {
            let r = k as f64 * dr;
            let wgt = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            s += wgt * g(r) * 4.0 * PI * r * r;
        }
        s * dr / 3.0
    }

    #[test]
    fn every_kernel_is_normalised() {
        for k in KernelKind::ALL {
            for h in [0.7, 1.0, 6.0] {
                let i = radial_integral(|r| k.w(r, h), k.support(h), 20_000);
                assert!((i - 1.0).abs() < 1e-9, "{k:?} h={h}: ∫W dV = {i}");
            }
        }
    }

    #[test]
    fn every_kernel_has_integral_f_r2_equal_3() {
        // ∫ F r² dV = −∫ W′ r dV = 3 ∫ W dV = 3 (integration by parts).
        for k in KernelKind::ALL {
            let h = 1.3;
            let i = radial_integral(|r| k.f(r, h) * r * r, k.support(h), 20_000);
            assert!((i - 3.0).abs() < 1e-8, "{k:?}: ∫F r² dV = {i}");
        }
    }

    #[test]
    fn f_is_minus_w_prime_over_r() {
        for k in KernelKind::ALL {
            let h = 1.1;
            for i in 1..200 {
                let r = i as f64 * k.support(h) / 200.0;
                let e = 1e-6;
                let dw = (k.w(r + e, h) - k.w(r - e, h)) / (2.0 * e);
                let f = k.f(r, h);
                assert!(
                    (f + dw / r).abs() < 1e-6 * (1.0 + f.abs()),
                    "{k:?} r={r}: F={f}, -W'/r={}",
                    -dw / r
                );
            }
        }
    }

    #[test]
    fn kernels_vanish_at_and_beyond_support() {
        for k in KernelKind::ALL {
            let h = 2.0;
            assert_eq!(k.w(k.support(h), h), 0.0);
            assert_eq!(k.f(k.support(h), h), 0.0);
            assert_eq!(k.w(10.0, h), 0.0);
            assert!(k.w(0.0, h) > 0.0 && k.f(0.0, h).is_finite());
        }
    }

    #[test]
    fn cubic_lattice_with_h_1_2_a_has_56_neighbours() {
        // MODEL §1: h = 1.2 a on a simple-cubic lattice of spacing a gives exactly 56 neighbours within 2h.
        let a = 1.0;
        let rc = KernelKind::CubicSpline.support(1.2 * a);
        let mut n = 0;
        for i in -3i32..=3 {
            for j in -3i32..=3 {
                for k in -3i32..=3 {
                    let r = ((i * i + j * j + k * k) as f64).sqrt() * a;
                    if r > 0.0 && r < rc {
                        n += 1;
                    }
                }
            }
        }
        assert_eq!(n, 56);
    }
}
