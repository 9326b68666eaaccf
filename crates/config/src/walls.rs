//! Wall lattices (`kind = "wall"`, MODEL.md §6): which keys a lattice of each kind may have, the
//! wall's axis, plane, fluid side and velocity (derived where they can be), its thickness, and
//! fluid lattices kept on the fluid side of every wall plane; the `[walls]` parameters.

use mesomix_engine::geometry::SimBox;
use mesomix_engine::spec::{LatticeSpec, WallGuard, WallParams, WallSpec};

use crate::common::{AXES, Round, approx, axis_index, derived, largest_support};
use crate::reader::{Ctx, Tv, Values};
use crate::schema::{self, fmt_number};
use crate::tree::Origin;

/// The keys only a wall may have.
const WALL_KEYS: [&str; 3] = ["wall_axis", "wall_plane", "wall_velocity"];

/// "x", "x and z", "x, y and z".
fn axis_list(axes: &[usize]) -> String {
    let names: Vec<&str> = axes.iter().map(|&k| AXES[k]).collect();
    match names.as_slice() {
        [] => String::new(),
        [one] => (*one).to_owned(),
        [head @ .., last] => format!("{} and {last}", head.join(", ")),
    }
}

/// The `[walls]` parameters; the repulsion defaults are derived from the wall lattices (range:
/// a quarter of the smallest wall spacing along its axis) and the temperature (10 k_BT), and
/// written back into the resolved configuration.
pub(super) fn wall_params(
    w: &mut Values,
    lattices: &[LatticeSpec],
    temperature: f64,
) -> Option<WallParams> {
    let range = match w.float("repulsion_range") {
        Some(r) => r,
        None => {
            let r = lattices
                .iter()
                .filter_map(|l| l.wall.map(|s| 0.25 * l.spacing()[s.axis]))
                .fold(f64::INFINITY, f64::min);
            let r = if r.is_finite() { r } else { 0.0 };
            w.set("repulsion_range", derived(Tv::Float(r)));
            r
        }
    };
    let energy = match w.float("repulsion_energy") {
        Some(e) => e,
        None => {
            let e = (10.0 * temperature).min(f64::MAX);
            w.set("repulsion_energy", derived(Tv::Float(e)));
            e
        }
    };
    Some(WallParams {
        beta_max_velocity: w.float("beta_max_velocity")?,
        beta_max_phi: w.float("beta_max_phi")?,
        guard: w.name("guard")?.parse::<WallGuard>().ok()?,
        repulsion_range: range,
        repulsion_energy: energy,
    })
}

/// Per-lattice checks that need only the lattice's own keys: `wall_*` keys only on walls, no
/// thermal velocities on walls; and at least one fluid lattice when there are walls.
pub(super) fn lattice_kind_checks(lvals: &[Values], ctx: &mut Ctx) {
    let mut any_fluid = false;
    let mut first_wall: Option<&Values> = None;
    for lv in lvals {
        match lv.name("kind") {
            Some("wall") => {
                first_wall.get_or_insert(lv);
                if lv.given("arrangement") && lv.name("arrangement") != Some("simple_cubic") {
                    ctx.report(
                        lv.dotted("arrangement"),
                        &lv.origin("arrangement"),
                        format!(
                            "{} = \"{}\" is not allowed on a wall: wall lattices are simple \
                             cubic (their layers set the wall's plane and repulsion range)",
                            lv.dotted("arrangement"),
                            lv.name("arrangement").unwrap_or("?")
                        ),
                        Some(format!("remove {}", lv.dotted("arrangement"))),
                    );
                }
                if lv.name("velocity") == Some("thermal") {
                    ctx.report(
                        lv.dotted("velocity"),
                        &lv.origin("velocity"),
                        format!(
                            "{} = \"thermal\" is not allowed on a wall: wall particles are frozen \
                             (they move with the wall velocity)",
                            lv.dotted("velocity")
                        ),
                        Some(format!(
                            "remove {} (or set it to \"zero\"); to move the wall, set {}",
                            lv.dotted("velocity"),
                            lv.dotted("wall_velocity")
                        )),
                    );
                }
            }
            Some(_) => {
                any_fluid = true;
                for key in WALL_KEYS {
                    if lv.given(key) {
                        ctx.report(
                            lv.dotted(key),
                            &lv.origin(key),
                            format!(
                                "{} is only for kind = \"wall\"; {} is a fluid lattice{}",
                                lv.dotted(key),
                                lv.prefix,
                                if lv.given("kind") {
                                    ""
                                } else {
                                    " (kind = \"fluid\" is the default)"
                                }
                            ),
                            Some(format!(
                                "set {}.kind = \"wall\" to make it a wall, or remove {}",
                                lv.prefix,
                                lv.dotted(key)
                            )),
                        );
                    }
                }
            }
            // An unknown kind has been reported; do not guess.
            None => any_fluid = true,
        }
    }
    if let (false, Some(w)) = (any_fluid, first_wall) {
        ctx.report(
            "lattice",
            &w.origin("kind"),
            "every lattice is a wall (kind = \"wall\"); walls need at least one fluid lattice",
            Some(
                "add a fluid [[lattice]] (kind = \"fluid\", the default) on the fluid side of the \
                 wall planes"
                    .to_owned(),
            ),
        );
    }
}

/// The `WallSpec` of every wall lattice, with the derived `wall_axis`, `wall_plane` and
/// `wall_velocity` stored back into its values for the resolved text; then the thickness of each
/// wall and the fluid lattices against the wall planes.
pub(super) fn wall_specs(
    b: &SimBox,
    lattices: &mut [Option<LatticeSpec>],
    lvals: &mut [Values],
    ctx: &mut Ctx,
) {
    let tol = schema::GEOMETRY_TOLERANCE;
    let support = largest_support(lattices);
    let non_periodic: Vec<usize> = (0..3).filter(|&k| !b.periodic[k]).collect();
    for (slot, lv) in lattices.iter_mut().zip(lvals.iter_mut()) {
        if lv.name("kind") != Some("wall") {
            continue;
        }
        let Some(l) = slot.as_mut() else { continue };
        let Some(axis) = wall_axis(b, &non_periodic, lv, ctx) else {
            continue;
        };
        let Some(plane) = wall_plane(b, l, axis, lv, ctx) else {
            continue;
        };
        let a = AXES[axis];
        let fluid_side = if l.hi[axis] <= plane + tol {
            1.0
        } else if l.lo[axis] >= plane - tol {
            -1.0
        } else {
            ctx.report(
                lv.dotted("wall_plane"),
                &lv.origin("wall_plane"),
                format!(
                    "{} = {} lies inside the wall {}, which spans [{}, {}] along {a}; the wall \
                     must lie on one side of its plane",
                    lv.dotted("wall_plane"),
                    fmt_number(plane),
                    lv.prefix,
                    fmt_number(l.lo[axis]),
                    fmt_number(l.hi[axis])
                ),
                Some(format!(
                    "put the plane on the face next to the fluid: {} = {} (fluid above) or {} \
                     (fluid below)",
                    lv.dotted("wall_plane"),
                    fmt_number(l.hi[axis]),
                    fmt_number(l.lo[axis])
                )),
            );
            continue;
        };
        if let Some((support, si)) = support {
            let thickness = l.hi[axis] - l.lo[axis];
            if thickness + tol < support {
                let origin = lv
                    .get(if fluid_side > 0.0 { "lo" } else { "hi" })
                    .map_or(Origin::Implicit, |v| v.elem(axis).clone());
                ctx.report(
                    lv.prefix.clone(),
                    &origin,
                    format!(
                        "the wall {} is {} thick along {a}, thinner than the largest kernel \
                         support 2h = {} (of lattice.{si}); fluid particles next to the wall need \
                         a full support of wall particles",
                        lv.prefix,
                        approx(thickness, Round::Nearest),
                        approx(support, Round::Nearest)
                    ),
                    Some(format!(
                        "add layers: make the wall at least {} thick along {a} (extend {} away \
                         from the fluid, with {}.cells to match), or reduce the smoothing lengths",
                        approx(support, Round::Up),
                        lv.dotted(if fluid_side > 0.0 { "lo" } else { "hi" }),
                        lv.prefix
                    )),
                );
            }
        }
        let velocity = match lv.floats3("wall_velocity") {
            Some(u) => u,
            None if ctx.reported(&lv.dotted("wall_velocity")) => continue,
            None => {
                lv.set("wall_velocity", derived(Tv::Floats3([0.0; 3])));
                [0.0; 3]
            }
        };
        if velocity[axis] != 0.0 {
            let origin = lv
                .get("wall_velocity")
                .map_or(Origin::Implicit, |v| v.elem(axis).clone());
            ctx.report(
                lv.dotted("wall_velocity"),
                &origin,
                format!(
                    "{}[{axis}] = {} moves the wall along its axis {a}; wall particles are frozen, \
                     so a wall can only slide along its plane",
                    lv.dotted("wall_velocity"),
                    fmt_number(velocity[axis])
                ),
                Some(format!("make {}[{axis}] zero", lv.dotted("wall_velocity"))),
            );
            continue;
        }
        l.wall = Some(WallSpec {
            axis,
            plane,
            fluid_side,
            velocity,
        });
    }
    fluid_side_checks(lattices, lvals, ctx);
}

/// The wall's axis: given (and non-periodic) or the only non-periodic box axis.
fn wall_axis(b: &SimBox, non_periodic: &[usize], lv: &mut Values, ctx: &mut Ctx) -> Option<usize> {
    let key = lv.dotted("wall_axis");
    if let Some(name) = lv.name("wall_axis") {
        let k = axis_index(name)?;
        if b.periodic[k] {
            let help = match non_periodic {
                [] => format!(
                    "set box.periodic[{k}] = false (a wall bounds the box along {})",
                    AXES[k]
                ),
                _ => format!(
                    "set box.periodic[{k}] = false, or choose a non-periodic axis ({})",
                    axis_list(non_periodic)
                ),
            };
            ctx.report(
                key.clone(),
                &lv.origin("wall_axis"),
                format!(
                    "{key} = \"{name}\" is a periodic axis of the box (box.periodic[{k}] = true); \
                     a wall needs a non-periodic axis"
                ),
                Some(help),
            );
            return None;
        }
        return Some(k);
    }
    if ctx.reported(&key) {
        return None;
    }
    match non_periodic {
        [k] => {
            lv.set("wall_axis", derived(Tv::Enum(AXES[*k])));
            Some(*k)
        }
        [] => {
            ctx.report(
                key.clone(),
                &lv.origin("kind"),
                format!(
                    "{} is a wall, but the box is periodic along x, y and z; a wall needs a \
                     non-periodic axis",
                    lv.prefix
                ),
                Some(format!(
                    "make the axis normal to the wall non-periodic, e.g. box.periodic = [true, \
                     true, false] (then {key} = \"z\" is derived)"
                )),
            );
            None
        }
        several => {
            ctx.report(
                key.clone(),
                &lv.origin("kind"),
                format!(
                    "missing `{key}`: the box is non-periodic along {}, so the wall's axis cannot \
                     be derived",
                    axis_list(several)
                ),
                Some(format!(
                    "add `wall_axis = \"{}\"` (or another of {}) to {}",
                    AXES[several[0]],
                    axis_list(several),
                    lv.prefix
                )),
            );
            None
        }
    }
}

/// The wall's plane: given (inside the box) or the lattice face away from the box boundary.
fn wall_plane(
    b: &SimBox,
    l: &LatticeSpec,
    axis: usize,
    lv: &mut Values,
    ctx: &mut Ctx,
) -> Option<f64> {
    let tol = schema::GEOMETRY_TOLERANCE;
    let key = lv.dotted("wall_plane");
    let length = b.lengths[axis];
    let a = AXES[axis];
    if let Some(plane) = lv.float("wall_plane") {
        if plane < -tol || plane > length + tol {
            ctx.report(
                key.clone(),
                &lv.origin("wall_plane"),
                format!(
                    "{key} = {} is outside the box along {a}, [0, {}]",
                    fmt_number(plane),
                    fmt_number(length)
                ),
                Some(format!(
                    "make {key} in [0, {}] (box.lengths[{axis}]); it is a position along {a}",
                    fmt_number(length)
                )),
            );
            return None;
        }
        return Some(plane);
    }
    if ctx.reported(&key) {
        return None;
    }
    let plane = if l.lo[axis].abs() <= tol {
        l.hi[axis]
    } else if (l.hi[axis] - length).abs() <= tol {
        l.lo[axis]
    } else {
        ctx.report(
            key.clone(),
            &lv.origin("kind"),
            format!(
                "missing `{key}`: the wall {} spans [{}, {}] along {a} and touches neither box \
                 face (0 or {}), so its plane cannot be derived",
                lv.prefix,
                fmt_number(l.lo[axis]),
                fmt_number(l.hi[axis]),
                fmt_number(length)
            ),
            Some(format!(
                "add `wall_plane = {}` (or {}): the face of {} next to the fluid",
                fmt_number(l.hi[axis]),
                fmt_number(l.lo[axis]),
                lv.prefix
            )),
        );
        return None;
    };
    lv.set("wall_plane", derived(Tv::Float(plane)));
    Some(plane)
}

/// No fluid lattice may reach past a wall plane into the wall's side, where the two lattices
/// overlap in the other two axes.
fn fluid_side_checks(lattices: &[Option<LatticeSpec>], lvals: &[Values], ctx: &mut Ctx) {
    let tol = schema::GEOMETRY_TOLERANCE;
    for (wl, wv) in lattices.iter().zip(lvals) {
        let Some((w, spec)) = wl.as_ref().and_then(|w| Some((w, w.wall?))) else {
            continue;
        };
        let k = spec.axis;
        let a = AXES[k];
        for (fl, fv) in lattices.iter().zip(lvals) {
            let Some(f) = fl.as_ref().filter(|f| f.wall.is_none()) else {
                continue;
            };
            if fv.name("kind") != Some("fluid") {
                continue;
            }
            let beside = (0..3)
                .filter(|&j| j != k)
                .all(|j| f.hi[j].min(w.hi[j]) - f.lo[j].max(w.lo[j]) > tol);
            if !beside {
                continue;
            }
            let (reach, end, side, bound) = if spec.fluid_side > 0.0 {
                (f.lo[k], "lo", "below", "at least")
            } else {
                (f.hi[k], "hi", "above", "at most")
            };
            if spec.fluid_distance(reach) >= -tol {
                continue;
            }
            let origin = fv.get(end).map_or(Origin::Implicit, |v| v.elem(k).clone());
            ctx.report(
                fv.prefix.clone(),
                &origin,
                format!(
                    "the fluid {} reaches {a} = {}, past the plane {a} = {} of the wall {} into \
                     the wall's side ({side} the plane); fluid must stay on the fluid side of \
                     every wall plane",
                    fv.prefix,
                    fmt_number(reach),
                    fmt_number(spec.plane),
                    wv.prefix
                ),
                Some(format!(
                    "make {}[{k}] {bound} {}, or move the wall ({}.wall_plane, {}.lo, {}.hi)",
                    fv.dotted(end),
                    fmt_number(spec.plane),
                    wv.prefix,
                    wv.prefix,
                    wv.prefix
                )),
            );
        }
    }
}
