//! Run-time selection of a wider instruction set for the hot lane loops (apart from physics).
//!
//! The pair passes are written as loops over fixed-size lanes (structure of arrays) that the
//! compiler vectorises. The baseline x86-64 target has only SSE2 (two f64 per register); [`wide`]
//! runs a closure compiled for AVX2 (four f64, eight u32) where the CPU has it. Only the
//! instruction set changes, never the operations: no fused multiply-add is ever emitted (Rust does
//! not contract `a * b + c`), and IEEE addition, multiplication, division and square root are
//! correctly rounded in every width, so both builds give the same bits (the trajectory-hash tests
//! and `mesomix bench --hash` check it).

/// A piece of lane work for [`wide`]. Implementations mark `run` `#[inline(always)]`, so that its
/// body is compiled into the AVX2 function (a closure would be called, not inlined, and stay at
/// the baseline).
pub trait Lanes {
    /// What the work returns.
    type Output;
    /// Do it.
    fn run(self) -> Self::Output;
}

/// `work.run()`, compiled for AVX2 when the CPU has it (detected at run time, cached by `std`),
/// else for the baseline target. Hot loops call this once per chunk of work, so the check costs
/// nothing.
#[inline(always)]
pub fn wide<L: Lanes>(work: L) -> L::Output {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512dq")
    {
        // SAFETY: as for `avx2` below, with the four AVX-512 subsets just detected.
        return unsafe { avx512(work) };
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: `avx2` is safe Rust whose only requirement is that the CPU executes AVX2
        // instructions (its `#[target_feature]`); that was just detected at run time. (Measured:
        // the lane loops in 256-bit registers cut the instructions of the force pass, its Philox
        // blocks and the density pass substantially against the SSE2 baseline,
        // docs/performance.md.)
        return unsafe { avx2(work) };
    }
    work.run()
}

/// `work.run()` with AVX2 enabled (`run` is inlined here).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn avx2<L: Lanes>(work: L) -> L::Output {
    work.run()
}

/// `work.run()` with AVX-512 (F, VL, BW, DQ) enabled (`run` is inlined here).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq")]
fn avx512<L: Lanes>(work: L) -> L::Output {
    work.run()
}
