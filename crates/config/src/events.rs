//! `[[event]]` (changes of values during the run) and `[[profile]]` (binned, time-averaged
//! profiles): their cross-checks against the lattices and the run, and their engine types.

use mesomix_engine::spec::{Action, LatticeSpec};

use crate::common::RunSection;
use crate::plan::{Event, EventTime};

use crate::common::{AXES, axis_index, no_effect_when_fixed};
use crate::plan::ProfileSpec;
use crate::reader::{Ctx, Target, Tv, Values};
use crate::schema::fmt_number;

/// The events, in input order; `None` if some event has a problem.
pub(super) fn events(
    evs: &[Values],
    lvals: Option<&[Values]>,
    lattices: Option<&[Option<LatticeSpec>]>,
    run: Option<&RunSection>,
    motion: Option<(&str, bool)>,
    ctx: &mut Ctx,
) -> Option<Vec<Event>> {
    let mut out = Vec::new();
    let mut ok = true;
    for ev in evs {
        match event(ev, lvals, lattices, run, motion, ctx) {
            Some(e) => out.push(e),
            None => ok = false,
        }
    }
    ok.then_some(out)
}

fn event(
    ev: &Values,
    lvals: Option<&[Values]>,
    lattices: Option<&[Option<LatticeSpec>]>,
    run: Option<&RunSection>,
    motion: Option<(&str, bool)>,
    ctx: &mut Ctx,
) -> Option<Event> {
    let at = event_time(ev, run, ctx);
    let mut actions = Vec::new();
    let mut ok = true;
    for a in ev.sets("set").unwrap_or(&[]) {
        let key = format!("{}.set.{}", ev.prefix, a.target.path());
        let action = match (a.target, &a.val.tv) {
            (Target::BodyForce, Tv::Floats3(g)) => {
                if let Some(("fixed", given)) = motion {
                    no_effect_when_fixed(&key, *g, &a.val.origin, given, ctx);
                }
                Some(Action::BodyForce(*g))
            }
            (Target::Phi(n), Tv::Float(phi)) => {
                wall_index(&key, n, "phi", &a.key_origin, lvals, ctx).then_some(Action::WallPhi {
                    lattice: n,
                    phi: *phi,
                })
            }
            (Target::WallVelocity(n), Tv::Floats3(u)) => {
                if !wall_index(&key, n, "wall_velocity", &a.key_origin, lvals, ctx) {
                    None
                } else {
                    if let Some(("fixed", given)) = motion {
                        no_effect_when_fixed(&key, *u, &a.val.origin, given, ctx);
                    }
                    let axis = lattices
                        .and_then(|ls| ls.get(n))
                        .and_then(|l| l.as_ref()?.wall.map(|w| w.axis));
                    match axis {
                        Some(k) if u[k] != 0.0 => {
                            ctx.report(
                                key.clone(),
                                a.val.elem(k),
                                format!(
                                    "{key}[{k}] = {} would move the wall lattice.{n} along its \
                                     axis {}; wall particles are frozen, so a wall can only slide \
                                     along its plane",
                                    fmt_number(u[k]),
                                    AXES[k]
                                ),
                                Some(format!("make {key}[{k}] zero")),
                            );
                            None
                        }
                        _ => Some(Action::WallVelocity {
                            lattice: n,
                            velocity: *u,
                        }),
                    }
                }
            }
            _ => None,
        };
        match action {
            Some(action) => actions.push(action),
            None => ok = false,
        }
    }
    ev.sets("set")?;
    (ok && !actions.is_empty()).then_some(Event { at: at?, actions })
}

/// Whether lattice `n` exists and is a wall; reports otherwise.
fn wall_index(
    key: &str,
    n: usize,
    what: &str,
    origin: &crate::tree::Origin,
    lvals: Option<&[Values]>,
    ctx: &mut Ctx,
) -> bool {
    let Some(lvals) = lvals else {
        return false;
    };
    let walls: Vec<String> = lvals
        .iter()
        .filter(|lv| lv.name("kind") == Some("wall"))
        .map(|lv| lv.prefix.clone())
        .collect();
    let walls_text = if walls.is_empty() {
        "there is no wall lattice: make one with kind = \"wall\"".to_owned()
    } else {
        format!("the wall lattices are {}", walls.join(", "))
    };
    let Some(lv) = lvals.get(n) else {
        let len = lvals.len();
        ctx.report(
            key,
            origin,
            format!(
                "lattice {n} does not exist: there {} {len} lattice{}, numbered from 0 as in \
                 `--set`",
                if len == 1 { "is" } else { "are" },
                if len == 1 { "" } else { "s" }
            ),
            Some(format!("use the index of a wall lattice; {walls_text}")),
        );
        return false;
    };
    match lv.name("kind") {
        Some("wall") => true,
        // An unknown kind has been reported already.
        None => false,
        Some(_) => {
            ctx.report(
                key,
                origin,
                format!(
                    "{} is a fluid lattice; only a wall's {what} can change during the run",
                    lv.prefix
                ),
                Some(format!(
                    "use the index of a wall lattice ({walls_text}), or make {} a wall \
                     (kind = \"wall\")",
                    lv.prefix
                )),
            );
            false
        }
    }
}

/// When the event fires: exactly one of `at_time` and `at_step`, before the end of the run.
fn event_time(ev: &Values, run: Option<&RunSection>, ctx: &mut Ctx) -> Option<EventTime> {
    let time_key = ev.dotted("at_time");
    let step_key = ev.dotted("at_step");
    let at = match (ev.get("at_time"), ev.get("at_step")) {
        (Some(_), Some(sv)) => {
            ctx.report(
                step_key.clone(),
                &sv.origin,
                format!("{time_key} and {step_key} are both given; an event happens at one time"),
                Some(format!("remove {time_key} or {step_key}")),
            );
            return None;
        }
        (Some(_), None) => EventTime::Time(ev.float("at_time")?),
        (None, Some(_)) => EventTime::Step(u64::try_from(ev.int("at_step")?).ok()?),
        (None, None) => {
            if !ctx.reported(&time_key) && !ctx.reported(&step_key) {
                ctx.report(
                    ev.prefix.clone(),
                    &ev.origin("set"),
                    format!("{} has neither at_time nor at_step", ev.prefix),
                    Some(format!(
                        "add `at_time = 100.0` (a time) or `at_step = 10000` (a step from the \
                         start of the run) to {}",
                        ev.prefix
                    )),
                );
            }
            return None;
        }
    };
    let Some(r) = run else {
        return Some(at);
    };
    let total = r.equilibration_steps.saturating_add(r.steps);
    let lengthen = "or lengthen the run (run.steps)";
    match at {
        EventTime::Step(n) if n >= total => {
            ctx.report(
                step_key.clone(),
                &ev.origin("at_step"),
                format!(
                    "{step_key} = {n} is at or after the end of the run, step \
                     equilibration_steps + steps = {} + {} = {total}, so it would never fire",
                    r.equilibration_steps, r.steps
                ),
                Some(format!("make {step_key} less than {total}, {lengthen}")),
            );
            None
        }
        EventTime::Time(t) if t >= total as f64 * r.dt => {
            let end = total as f64 * r.dt;
            ctx.report(
                time_key.clone(),
                &ev.origin("at_time"),
                format!(
                    "{time_key} = {} is at or after the end of the run, (equilibration_steps + \
                     steps) × dt = ({} + {}) × {} = {}, so it would never fire",
                    fmt_number(t),
                    r.equilibration_steps,
                    r.steps,
                    fmt_number(r.dt),
                    fmt_number(end)
                ),
                Some(format!(
                    "make {time_key} less than {}, {lengthen}",
                    fmt_number(end)
                )),
            );
            None
        }
        at => Some(at),
    }
}

/// The profile requests, in input order; `None` if some has a problem.
pub(super) fn profiles(
    ps: &[Values],
    run: Option<&RunSection>,
    ctx: &mut Ctx,
) -> Option<Vec<ProfileSpec>> {
    let mut out = Vec::new();
    let mut ok = true;
    for p in ps {
        match profile(p, run, ctx) {
            Some(spec) => out.push(spec),
            None => ok = false,
        }
    }
    ok.then_some(out)
}

fn profile(p: &Values, run: Option<&RunSection>, ctx: &mut Ctx) -> Option<ProfileSpec> {
    let window = p.float("window");
    if let (Some(w), Some(r)) = (window, run) {
        let interval = r.dt * r.sample_every as f64;
        if w < interval {
            ctx.report(
                p.dotted("window"),
                &p.origin("window"),
                format!(
                    "{} = {} is shorter than the sampling interval run.dt × run.sample_every = \
                     {} × {} = {}, so some windows would hold no sample",
                    p.dotted("window"),
                    fmt_number(w),
                    fmt_number(r.dt),
                    r.sample_every,
                    fmt_number(interval)
                ),
                Some(format!(
                    "make {} at least {}, or sample more often (run.sample_every)",
                    p.dotted("window"),
                    fmt_number(interval)
                )),
            );
            return None;
        }
    }
    if p.get("window").is_none() && ctx.reported(&p.dotted("window")) {
        return None;
    }
    Some(ProfileSpec {
        axis: axis_index(p.name("axis")?)?,
        bins: usize::try_from(p.int("bins")?).ok()?,
        window,
    })
}
