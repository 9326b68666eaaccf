//! Helpers that several section readers share (axis names, the rounding of computed numbers in
//! messages, derived values, the largest support): a module that depends on the reader and the
//! key table only, so that the section modules depend on it and never on each other.

use mesomix_engine::spec::{LatticeSpec, RunParams};

use crate::reader::{Ctx, Tv, Val};
use crate::schema::fmt_number;
use crate::tree::Origin;

pub(crate) const AXES: [&str; 3] = ["x", "y", "z"];

/// A computed number for a message: at most 6 decimals, rounded down (`Round::Down`, for "at
/// most" advice), up (`Round::Up`, for "at least") or to nearest.
pub(crate) fn approx(v: f64, round: Round) -> String {
    let scaled = v * 1e6;
    let r = match round {
        Round::Down => scaled.floor(),
        Round::Up => scaled.ceil(),
        Round::Nearest => scaled.round(),
    } / 1e6;
    if !r.is_finite() {
        return fmt_number(v);
    }
    let s = format!("{r:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

#[derive(Clone, Copy)]
pub(crate) enum Round {
    Down,
    Up,
    Nearest,
}

/// A value derived by the configuration layer (no origin in the file or the overrides).
pub(crate) fn derived(tv: Tv) -> Val {
    Val {
        tv,
        origin: Origin::Implicit,
        elems: [Origin::Implicit, Origin::Implicit, Origin::Implicit],
    }
}

/// The largest kernel support 2h over the lattices, and the index of the first lattice that has
/// it; `None` if some lattice is invalid.
pub(crate) fn largest_support(lattices: &[Option<LatticeSpec>]) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    for (i, l) in lattices.iter().enumerate() {
        let support = 2.0 * l.as_ref()?.smoothing_length;
        if best.is_none_or(|(b, _)| support > b) {
            best = Some((support, i));
        }
    }
    best
}

/// A nonzero body force or wall velocity (`key = value`) with fixed particles: it would have no
/// effect, which is reported.
pub(crate) fn no_effect_when_fixed(
    key: &str,
    value: [f64; 3],
    origin: &Origin,
    motion_given: bool,
    ctx: &mut Ctx,
) {
    if value.iter().all(|&x| x == 0.0) {
        return;
    }
    ctx.report(
        key,
        origin,
        format!(
            "{key} = {} has no effect with run.motion = \"fixed\"{}: fixed particles never move",
            Tv::Floats3(value).to_toml(),
            if motion_given { "" } else { " (the default)" }
        ),
        Some(format!(
            "set run.motion = \"moving\" for a flow, or make {key} zero"
        )),
    );
}

/// `x`, `y` or `z` → 0, 1, 2.
pub(crate) fn axis_index(name: &str) -> Option<usize> {
    AXES.iter().position(|a| *a == name)
}

/// The `[run]` section read: the engine's time stepping and the run plan's schedule (the
/// section readers of events and profiles check against both).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunSection {
    /// What the engine gets.
    pub params: RunParams,
    /// Δt (also in `params`).
    pub dt: f64,
    /// `run.equilibration_steps`.
    pub equilibration_steps: u64,
    /// `run.steps`.
    pub steps: u64,
    /// `run.sample_every`.
    pub sample_every: u64,
}
