//! Multiscale (MODEL.md §2, §8): the `[smoothing]` policy and the `[[interface]]` resolution
//! interfaces, with their cross-checks against the run, the box and the lattices.

use mesomix_engine::geometry::SimBox;
use mesomix_engine::spec::{InterfaceSpec, SmoothingParams, SplitPlacement};

use crate::common::{AXES, axis_index};
use crate::reader::{Ctx, Values};
use crate::schema::{self, fmt_number};

/// `run.motion` and whether it was written (see `events`).
type MotionArg<'a> = Option<(&'a str, bool)>;

/// " (the default)" when `run.motion` was not written.
fn default_note(given: bool) -> &'static str {
    if given { "" } else { " (the default)" }
}

/// The smoothing-length policy; a variable h needs moving particles.
pub(super) fn smoothing(
    sv: &Values,
    motion: MotionArg<'_>,
    ctx: &mut Ctx,
) -> Option<SmoothingParams> {
    let variable = sv.bool("variable");
    if let (Some(true), Some(("fixed", given))) = (variable, motion) {
        let key = sv.dotted("variable");
        ctx.report(
            key.clone(),
            &sv.origin("variable"),
            format!(
                "{key} = true needs run.motion = \"moving\", found \"fixed\"{}: fixed particles \
                 keep the smoothing length of their lattice",
                default_note(given)
            ),
            Some(format!(
                "set run.motion = \"moving\", or {key} = false (a fixed lattice already has the \
                 h of its spacing)"
            )),
        );
    }
    let grad_h = sv.bool("grad_h");
    let iterations = u32::try_from(sv.int("fixed_point_iterations")?).ok()?;
    // A fixed h has no grad-h term: the key (default `true`) is ignored then, like `h0`.
    Some(SmoothingParams {
        variable: variable?,
        h0: sv.float("h0")?,
        grad_h: variable? && grad_h?,
        fixed_point_iterations: iterations,
    })
}

/// The zone span [lo, hi] of an interface along its axis.
fn span(f: &InterfaceSpec) -> (f64, f64) {
    let [wr, wo, wc] = f.widths;
    if f.fine_below {
        (f.center - wr - 0.5 * wo, f.center + 0.5 * wo + wc)
    } else {
        (f.center - 0.5 * wo - wc, f.center + 0.5 * wo + wr)
    }
}

/// `[a, b]`.
fn interval(a: f64, b: f64) -> String {
    format!("[{}, {}]", approx(a), approx(b))
}

/// A coordinate for messages: short, without round-off noise.
fn approx(x: f64) -> String {
    crate::common::approx(x, crate::common::Round::Nearest)
}

/// The interfaces, in input order, with their checks: moving particles, centre and zone inside
/// the box, zones of one axis apart, and every fluid lattice's mass fine or coarse. `None` if
/// some interface is incomplete.
pub(super) fn interfaces(
    ivals: &[Values],
    sim_box: Option<&SimBox>,
    lvals: Option<&[Values]>,
    motion: MotionArg<'_>,
    ctx: &mut Ctx,
) -> Option<Vec<InterfaceSpec>> {
    if let (Some(first), Some(("fixed", given))) = (ivals.first(), motion) {
        let n = ivals.len();
        ctx.report(
            "interface",
            &first.origin("axis"),
            format!(
                "{n} [[interface]] section{} given, but run.motion = \"fixed\"{}: particles split \
                 and merge only as they move across an interface",
                if n == 1 { " is" } else { "s are" },
                default_note(given)
            ),
            Some(
                "set run.motion = \"moving\" (and usually smoothing.variable = true), or remove \
                 the [[interface]] sections"
                    .to_owned(),
            ),
        );
    }
    let specs: Vec<Option<InterfaceSpec>> = ivals.iter().map(interface).collect();
    if let Some(b) = sim_box {
        for (f, iv) in specs.iter().zip(ivals) {
            if let Some(f) = f {
                box_checks(b, f, iv, ctx);
            }
        }
        overlap_checks(b, &specs, ivals, ctx);
    }
    if let Some(lvals) = lvals {
        mass_checks(&specs, ivals, lvals, ctx);
    }
    specs.into_iter().collect()
}

fn interface(iv: &Values) -> Option<InterfaceSpec> {
    Some(InterfaceSpec {
        axis: axis_index(iv.name("axis")?)?,
        center: iv.float("center")?,
        widths: iv.floats3("widths")?,
        fine_below: iv.name("fine_side")? == "below",
        fine_mass: iv.float("fine_mass")?,
        split: u32::try_from(iv.int("split")?).ok()?,
        placement: iv.name("split_placement")?.parse::<SplitPlacement>().ok()?,
        candidates: u32::try_from(iv.int("split_candidates")?).ok()?,
    })
}

/// The centre inside [0, L] along the axis; along a non-periodic axis the whole zone inside the
/// box, along a periodic one a zone no longer than the box.
fn box_checks(b: &SimBox, f: &InterfaceSpec, iv: &Values, ctx: &mut Ctx) {
    let tol = schema::GEOMETRY_TOLERANCE;
    let k = f.axis;
    let (a, length) = (AXES[k], b.lengths[k]);
    let center_key = iv.dotted("center");
    if f.center < -tol || f.center > length + tol {
        ctx.report(
            center_key.clone(),
            &iv.origin("center"),
            format!(
                "{center_key} = {} is outside the box along {a}, [0, {}]",
                fmt_number(f.center),
                fmt_number(length)
            ),
            Some(format!(
                "make {center_key} in [0, {}] (box.lengths[{k}]); it is a position along {a}",
                fmt_number(length)
            )),
        );
        return;
    }
    let [wr, wo, wc] = f.widths;
    let total = wr + wo + wc;
    let (lo, hi) = span(f);
    let widths_key = iv.dotted("widths");
    let zones = format!(
        "refining {} + overlap {} + coarsening {}, fine side {}",
        fmt_number(wr),
        fmt_number(wo),
        fmt_number(wc),
        if f.fine_below { "below" } else { "above" }
    );
    if b.periodic[k] {
        if total > length + tol {
            ctx.report(
                widths_key.clone(),
                &iv.origin("widths"),
                format!(
                    "the zone of {} is {} wide ({zones}), wider than the periodic box along {a}, \
                     box.lengths[{k}] = {}",
                    iv.prefix,
                    approx(total),
                    fmt_number(length)
                ),
                Some(format!(
                    "narrow {widths_key} to at most {} in all, or enlarge box.lengths[{k}]",
                    fmt_number(length)
                )),
            );
        }
        return;
    }
    if lo >= -tol && hi <= length + tol {
        return;
    }
    // Allowed centres: [c_min, c_max] with the zone inside [0, L].
    let (below, above) = (hi - f.center, f.center - lo);
    let (c_min, c_max) = (above, length - below);
    let help = if c_min <= c_max + tol {
        format!(
            "move {center_key} into [{}, {}], or narrow {widths_key}",
            approx(c_min),
            approx(c_max)
        )
    } else {
        format!(
            "narrow {widths_key} to at most {} in all, or enlarge box.lengths[{k}]",
            fmt_number(length)
        )
    };
    ctx.report(
        iv.prefix.clone(),
        &iv.origin("center"),
        format!(
            "the zone of {} spans {} along {a} ({zones}, around {center_key} = {}), which leaves \
             the box [0, {}] along the non-periodic axis {a}",
            iv.prefix,
            interval(lo, hi),
            fmt_number(f.center),
            fmt_number(length)
        ),
        Some(help),
    );
}

/// No two interfaces along the same axis with overlapping zones (they may touch); minimum image
/// along a periodic axis.
fn overlap_checks(b: &SimBox, specs: &[Option<InterfaceSpec>], ivals: &[Values], ctx: &mut Ctx) {
    let tol = schema::GEOMETRY_TOLERANCE;
    for j in 0..specs.len() {
        for i in 0..j {
            let (Some(f), Some(g)) = (&specs[i], &specs[j]) else {
                continue;
            };
            if f.axis != g.axis {
                continue;
            }
            let k = f.axis;
            let length = b.lengths[k];
            let shifts: &[f64] = if b.periodic[k] {
                &[0.0, -1.0, 1.0]
            } else {
                &[0.0]
            };
            let (fa, fb) = span(f);
            let (ga, gb) = span(g);
            let Some((lo, hi, s)) = shifts.iter().find_map(|&s| {
                let (lo, hi) = (fa.max(ga + s * length), fb.min(gb + s * length));
                (hi - lo > tol).then_some((lo, hi, s))
            }) else {
                continue;
            };
            let shared = if s == 0.0 {
                interval(lo, hi)
            } else {
                // In the frame of each interface's own zone.
                format!(
                    "{} ≡ {} through the periodic boundary along {}",
                    interval(lo, hi),
                    interval(lo - s * length, hi - s * length),
                    AXES[k]
                )
            };
            let (pi, pj) = (&ivals[i].prefix, &ivals[j].prefix);
            ctx.report(
                pj.clone(),
                &ivals[j].origin("center"),
                format!(
                    "the zone of {pj}, {} along {}, overlaps the zone of {pi}, {}: both cover {shared}",
                    interval(ga, gb),
                    AXES[k],
                    interval(fa, fb)
                ),
                Some(format!(
                    "zones of interfaces along one axis may touch but not overlap: move \
                     {pj}.center or {pi}.center, or narrow their widths"
                )),
            );
        }
    }
}

/// Every fluid lattice's `mass` and `alternate_mass` equal the fine or the coarse mass of every
/// interface (exact float equality: the engine tells fine from coarse by mass).
fn mass_checks(specs: &[Option<InterfaceSpec>], ivals: &[Values], lvals: &[Values], ctx: &mut Ctx) {
    for lv in lvals {
        // Walls are exempt; an unknown kind has been reported.
        if lv.name("kind") != Some("fluid") {
            continue;
        }
        for key in ["mass", "alternate_mass"] {
            let Some(m) = lv.float(key) else { continue };
            let bad = specs.iter().zip(ivals).find_map(|(f, iv)| {
                f.filter(|f| m != f.fine_mass && m != f.coarse_mass())
                    .map(|f| (f, iv))
            });
            let Some((f, iv)) = bad else { continue };
            let lkey = lv.dotted(key);
            ctx.report(
                lkey.clone(),
                &lv.origin(key),
                format!(
                    "{lkey} = {} is neither the fine mass {}.fine_mass = {} nor the coarse mass \
                     split × fine_mass = {} × {} = {} of {}; with interfaces every fluid lattice \
                     holds fine or coarse particles (exactly two fluid masses)",
                    fmt_number(m),
                    iv.prefix,
                    fmt_number(f.fine_mass),
                    f.split,
                    fmt_number(f.fine_mass),
                    fmt_number(f.coarse_mass()),
                    iv.prefix
                ),
                Some(format!(
                    "make {lkey} {} (fine) or {} (coarse), or change {}.fine_mass or {}.split \
                     (walls are exempt)",
                    fmt_number(f.fine_mass),
                    fmt_number(f.coarse_mass()),
                    iv.prefix,
                    iv.prefix
                )),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zone_spans_follow_the_fine_side() {
        let f = InterfaceSpec {
            widths: [3.0, 2.0, 1.0],
            ..InterfaceSpec::paper(2, 54.5, true, 100.0)
        };
        assert_eq!(span(&f), (50.5, 56.5));
        let g = InterfaceSpec {
            fine_below: false,
            ..f
        };
        assert_eq!(span(&g), (52.5, 58.5));
    }
}
