//! From checked section values to the engine's `SimSpec`: enum mapping, derived quantities,
//! cross-checks between keys, and the resolved configuration text.

use mesomix_engine::geometry::SimBox;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::spec::{
    Arrangement, BoundsPolicy, Entropy, Eos, EosKind, FluidParams, InitialVelocity, Integrator,
    LatticeSpec, Mobility, Motion, NeighbourParams, RunParams, Scheme, SimSpec, SoluteIntegrator,
    SoluteParams,
};

use crate::common::RunSection;
pub(crate) use crate::common::{
    AXES, Round, approx, derived, largest_support, no_effect_when_fixed,
};
use crate::events::{events, profiles};
use crate::multiscale::{interfaces, smoothing};
use crate::plan::{OutputOptions, RunPlan};
use crate::reader::{Ctx, Tv, Val, Values};
use crate::schema::{self, SectionKind, fmt_number};
use crate::tree::{Origin, Table};
use crate::walls::{lattice_kind_checks, wall_params, wall_specs};

/// Everything read from a tree, section by section.
struct Sections {
    root: Values,
    boxs: Option<Values>,
    fluid: Option<Values>,
    eos: Option<Values>,
    conc: Option<Values>,
    kernel: Option<Values>,
    smoothing: Option<Values>,
    lattices: Option<Vec<Values>>,
    walls: Option<Values>,
    interfaces: Option<Vec<Values>>,
    run: Option<Values>,
    integrator: Option<Values>,
    neighbour: Option<Values>,
    events: Option<Vec<Values>>,
    output: Option<Values>,
    profiles: Option<Vec<Values>>,
}

impl Sections {
    /// The values of the `[table]` (or sub-table) section `name`.
    fn table(&self, name: &str) -> Option<&Values> {
        match name {
            "box" => self.boxs.as_ref(),
            "fluid" => self.fluid.as_ref(),
            "fluid.eos" => self.eos.as_ref(),
            "concentration" => self.conc.as_ref(),
            "kernel" => self.kernel.as_ref(),
            "smoothing" => self.smoothing.as_ref(),
            "run" => self.run.as_ref(),
            "run.integrator" => self.integrator.as_ref(),
            "neighbour" => self.neighbour.as_ref(),
            "output" => self.output.as_ref(),
            "walls" => self.walls.as_ref(),
            _ => None,
        }
    }

    /// The entries of the `[[tables]]` section `name`.
    fn tables(&self, name: &str) -> Option<&[Values]> {
        match name {
            "lattice" => self.lattices.as_deref(),
            "interface" => self.interfaces.as_deref(),
            "event" => self.events.as_deref(),
            "profile" => self.profiles.as_deref(),
            _ => None,
        }
    }

    /// `run.motion`, if valid.
    fn motion(&self) -> Option<&'static str> {
        self.run.as_ref().and_then(|r| r.name("motion"))
    }

    /// Whether `run.motion` was written (not the default).
    fn motion_given(&self) -> bool {
        self.run.as_ref().is_some_and(|r| r.given("motion"))
    }
}

/// Validate the whole tree. Returns the spec, the output options and the resolved text, or
/// `None` if any problem was recorded in `ctx`.
pub(crate) fn build(
    root: &Table,
    ctx: &mut Ctx,
) -> Option<(SimSpec, RunPlan, OutputOptions, String)> {
    let sec = |name: &str| schema::section(name).expect("schema section");
    let mut s = Sections {
        root: ctx.read_root(root),
        boxs: ctx.read_table_section(root, sec("box")),
        fluid: ctx.read_table_section(root, sec("fluid")),
        eos: ctx.read_table_section(root, sec("fluid.eos")),
        conc: ctx.read_table_section(root, sec("concentration")),
        kernel: ctx.read_table_section(root, sec("kernel")),
        smoothing: ctx.read_table_section(root, sec("smoothing")),
        lattices: ctx.read_tables_section(root, sec("lattice")),
        walls: ctx.read_table_section(root, sec("walls")),
        interfaces: ctx.read_tables_section(root, sec("interface")),
        run: ctx.read_table_section(root, sec("run")),
        integrator: ctx.read_table_section(root, sec("run.integrator")),
        neighbour: ctx.read_table_section(root, sec("neighbour")),
        events: ctx.read_tables_section(root, sec("event")),
        output: ctx.read_table_section(root, sec("output")),
        profiles: ctx.read_tables_section(root, sec("profile")),
    };
    let sim_box = s
        .boxs
        .as_ref()
        .and_then(|b| Some(SimBox::new(b.floats3("lengths")?, b.bools3("periodic")?)));
    let kernel = s
        .kernel
        .as_ref()
        .and_then(|k| k.name("kind")?.parse::<KernelKind>().ok());
    let eos = s.eos.as_mut().and_then(|e| eos(e, ctx));
    let fluid = s.fluid.as_ref().and_then(|f| {
        Some(FluidParams {
            temperature: f.float("temperature")?,
            molecule_mass: f.float("molecule_mass")?,
            diffusivity: f.float("diffusivity")?,
            shear_viscosity: f.float("shear_viscosity")?,
            bulk_viscosity: f.float("bulk_viscosity")?,
            eos: eos?,
            body_force: f.floats3("body_force")?,
        })
    });
    let solute = solute(s.conc.as_ref(), fluid.as_ref());
    let mut lattices = s
        .lattices
        .as_mut()
        .map(|ls| ls.iter_mut().map(|l| lattice(l, ctx)).collect::<Vec<_>>());
    if let Some(lv) = &s.lattices {
        lattice_kind_checks(lv, ctx);
    }
    if let (Some(b), Some(ls), Some(lv)) = (&sim_box, &mut lattices, &mut s.lattices) {
        wall_specs(b, ls, lv, ctx);
    }
    let walls = match (&mut s.walls, &lattices, &fluid) {
        (Some(w), Some(ls), Some(f)) => {
            let ls: Vec<LatticeSpec> = ls.iter().flatten().cloned().collect();
            wall_params(w, &ls, f.temperature)
        }
        _ => None,
    };
    let integrator = s.integrator.as_ref().and_then(integrator);
    let run = s.run.as_ref().and_then(|r| run_params(r, integrator?, ctx));
    let neighbour = match (&mut s.neighbour, &lattices) {
        (Some(n), Some(ls)) => neighbour(n, ls),
        _ => None,
    };
    let events = s.events.as_deref().and_then(|evs| {
        events(
            evs,
            s.lattices.as_deref(),
            lattices.as_deref(),
            run.as_ref(),
            s.motion().map(|m| (m, s.motion_given())),
            ctx,
        )
    });
    let motion = s.motion().map(|m| (m, s.motion_given()));
    let smoothing = s
        .smoothing
        .as_ref()
        .and_then(|sv| smoothing(sv, motion, ctx));
    let interfaces = s
        .interfaces
        .as_deref()
        .and_then(|ivs| interfaces(ivs, sim_box.as_ref(), s.lattices.as_deref(), motion, ctx));
    let profiles = s
        .profiles
        .as_deref()
        .and_then(|ps| profiles(ps, run.as_ref(), ctx));
    let output = s.output.as_ref().and_then(|o| {
        Some(OutputOptions {
            histogram_bins: usize::try_from(o.int("histogram_bins")?).ok()?,
            profiles: profiles?,
            xyz_every: u64::try_from(o.int("xyz_every")?).ok()?,
            vtk_every: u64::try_from(o.int("vtk_every")?).ok()?,
            h5md_every: u64::try_from(o.int("h5md_every")?).ok()?,
            checkpoint_every: u64::try_from(o.int("checkpoint_every")?).ok()?,
            trajectory_phase: o
                .name("trajectory_phase")?
                .parse::<crate::plan::TrajectoryPhase>()
                .ok()?,
        })
    });

    if let Some(o) = &s.output
        && let Some(every) = o.int("h5md_every").filter(|&v| v > 0)
        && !cfg!(feature = "h5md")
    {
        ctx.report(
            "output.h5md_every",
            &o.origin("h5md_every"),
            format!("h5md_every = {every}, but this mesomix was built without H5MD support"),
            Some(
                "rebuild with `cargo install --path crates/cli --features h5md` (needs the HDF5 \
                 library; Debian: libhdf5-dev), or write extended XYZ or VTK frames instead \
                 (output.xyz_every, output.vtk_every)"
                    .to_owned(),
            ),
        );
    }
    if let (Some(b), Some(bv), Some(ls)) = (&sim_box, &s.boxs, &lattices) {
        geometry_checks(b, bv, ls, s.lattices.as_deref().unwrap_or(&[]), ctx);
    }
    if let Some(ls) = &lattices {
        count_check(ls, ctx);
    }
    flow_checks(
        &s,
        sim_box.as_ref(),
        lattices.as_deref(),
        neighbour.as_ref(),
        ctx,
    );

    if !ctx.problems.is_empty() {
        return None;
    }
    let spec = SimSpec {
        sim_box: sim_box?,
        kernel: kernel?,
        fluid: fluid?,
        solute: solute?,
        lattices: lattices?.into_iter().collect::<Option<Vec<_>>>()?,
        run: run?.params,
        neighbour: neighbour?,
        walls: walls?,
        smoothing: smoothing?,
        interfaces: interfaces?,
    };
    let run = run?;
    let plan = RunPlan {
        equilibration_steps: run.equilibration_steps,
        steps: run.steps,
        sample_every: run.sample_every,
        events: events?,
    };
    let resolved = resolved_text(&s);
    Some((spec, plan, output?, resolved))
}

/// `Some(None)` for `scheme = "off"`, `Some(Some(..))` for a solute model, `None` if unknown.
fn solute(c: Option<&Values>, fluid: Option<&FluidParams>) -> Option<Option<SoluteParams>> {
    let c = c?;
    let scheme = match c.name("scheme")? {
        schema::SCHEME_OFF => return Some(None),
        name => name.parse::<Scheme>().ok()?,
    };
    let entropy = c.name("entropy")?.parse::<Entropy>().ok()?;
    let mobility = c.name("mobility")?.parse::<Mobility>().ok()?;
    let bounds = match c.name("bounds")? {
        "stop" => BoundsPolicy::Stop,
        "substep" => BoundsPolicy::Substep {
            max_depth: u32::try_from(c.int("max_substep_depth")?).ok()?,
        },
        _ => return None,
    };
    let antithetic = c.bool("antithetic")?;
    let fluid = fluid?;
    Some(Some(SoluteParams {
        scheme,
        entropy,
        mobility,
        diffusivity: fluid.diffusivity,
        molecule_mass: fluid.molecule_mass,
        bounds,
        antithetic,
    }))
}

/// One lattice, with its own consistency checks (`hi > lo`) and the derived smoothing length,
/// which is also stored back into `l` for the resolved text.
fn lattice(l: &mut Values, ctx: &mut Ctx) -> Option<LatticeSpec> {
    let lo = l.floats3("lo");
    let hi = l.floats3("hi");
    let mut ordered = true;
    if let (Some(lo), Some(hi), Some(hv)) = (lo, hi, l.get("hi")) {
        for k in 0..3 {
            if hi[k] <= lo[k] {
                ordered = false;
                ctx.report(
                    l.dotted("hi"),
                    hv.elem(k),
                    format!(
                        "hi[{k}] = {} is not above lo[{k}] = {}; the lattice fills [lo, hi), which would be empty along {}",
                        fmt_number(hi[k]),
                        fmt_number(lo[k]),
                        AXES[k]
                    ),
                    Some(format!("make {} larger than {} on every axis", l.dotted("hi"), l.dotted("lo"))),
                );
            }
        }
    }
    let (lo, hi) = (lo?, hi?);
    let cells = l.ints3("cells")?;
    let cells: [usize; 3] = [
        usize::try_from(cells[0]).ok()?,
        usize::try_from(cells[1]).ok()?,
        usize::try_from(cells[2]).ok()?,
    ];
    if !ordered {
        return None;
    }
    let arrangement = l.name("arrangement")?.parse::<Arrangement>().ok()?;
    let h = match l.float("smoothing_length") {
        Some(h) => h,
        None if l.get("smoothing_length").is_none() => {
            // The mean particle spacing n^(−1/3): the cell for simple cubic.
            let per_cell = arrangement.basis().len() as f64;
            let a = (0..3)
                .map(|k| (hi[k] - lo[k]) / cells[k] as f64 / per_cell.cbrt())
                .fold(0.0, f64::max);
            let h = schema::DEFAULT_H_OVER_SPACING * a;
            if !(h.is_finite() && h > 0.0) {
                let origin = l
                    .get("cells")
                    .map_or(Origin::Implicit, |v| v.origin.clone());
                ctx.report(
                    l.dotted("smoothing_length"),
                    &origin,
                    format!(
                        "the derived smoothing length 1.2 × {} is not a usable length",
                        fmt_number(a)
                    ),
                    Some(format!("set {} explicitly", l.dotted("smoothing_length"))),
                );
                return None;
            }
            l.set(
                "smoothing_length",
                Val {
                    tv: Tv::Float(h),
                    origin: Origin::Implicit,
                    elems: [Origin::Implicit, Origin::Implicit, Origin::Implicit],
                },
            );
            h
        }
        None => return None,
    };
    Some(LatticeSpec {
        lo,
        hi,
        cells,
        arrangement,
        mass: l.float("mass")?,
        phi: l.float("phi")?,
        velocity: l.name("velocity")?.parse::<InitialVelocity>().ok()?,
        smoothing_length: h,
        alternate_mass: l.float("alternate_mass"),
        wall: None,
    })
}

/// The equation of state, with the derived background pressure and Tait exponent stored back into
/// `e` for the resolved text. `exponent` given with `kind = "linear"` is a problem.
fn eos(e: &mut Values, ctx: &mut Ctx) -> Option<Eos> {
    let kind = e.name("kind")?.parse::<EosKind>().ok()?;
    let sound_speed = e.float("sound_speed");
    let density = e.float("density");
    let exponent = match (kind, e.get("exponent")) {
        (EosKind::Linear, Some(v)) => {
            ctx.report(
                e.dotted("exponent"),
                &v.origin,
                "exponent only applies to kind = \"tait\"; the linear equation of state has no exponent",
                Some(format!(
                    "remove {} or set {} = \"tait\"",
                    e.dotted("exponent"),
                    e.dotted("kind")
                )),
            );
            return None;
        }
        (EosKind::Linear, None) => schema::DEFAULT_TAIT_EXPONENT,
        (EosKind::Tait, Some(_)) => e.float("exponent")?,
        (EosKind::Tait, None) => {
            e.set(
                "exponent",
                derived(Tv::Float(schema::DEFAULT_TAIT_EXPONENT)),
            );
            schema::DEFAULT_TAIT_EXPONENT
        }
    };
    let (sound_speed, density) = (sound_speed?, density?);
    let background_pressure = match e.get("background_pressure") {
        Some(_) => e.float("background_pressure")?,
        None => {
            let pb = match kind {
                EosKind::Linear => sound_speed * sound_speed * density,
                EosKind::Tait => 0.0,
            };
            if !pb.is_finite() {
                ctx.report(
                    e.dotted("background_pressure"),
                    &e.get("sound_speed")
                        .map_or(Origin::Implicit, |v| v.origin.clone()),
                    format!(
                        "the derived background pressure c²ρ_0 = {}² × {} is not a finite number",
                        fmt_number(sound_speed),
                        fmt_number(density)
                    ),
                    Some(format!(
                        "reduce {} or {}, or set {}",
                        e.dotted("sound_speed"),
                        e.dotted("density"),
                        e.dotted("background_pressure")
                    )),
                );
                return None;
            }
            e.set("background_pressure", derived(Tv::Float(pb)));
            pb
        }
    };
    Some(Eos {
        kind,
        sound_speed,
        density,
        background_pressure,
        exponent,
    })
}

fn integrator(i: &Values) -> Option<Integrator> {
    // `groot_warren` is the only kind.
    i.name("kind")?;
    Some(Integrator::GrootWarren {
        lambda: i.float("lambda")?,
    })
}

/// The neighbour-list policy, with the derived skin (0.1 × the largest support) stored back into
/// `n`. `None` until every lattice is valid.
fn neighbour(n: &mut Values, lattices: &[Option<LatticeSpec>]) -> Option<NeighbourParams> {
    let support = largest_support(lattices)?.0;
    let skin = match n.get("skin") {
        Some(_) => n.float("skin")?,
        None => {
            let skin = support / schema::SUPPORT_OVER_DEFAULT_SKIN;
            n.set("skin", derived(Tv::Float(skin)));
            skin
        }
    };
    Some(NeighbourParams {
        skin,
        sort_every: u64::try_from(n.int("sort_every")?).ok()?,
    })
}

fn run_params(r: &Values, integrator: Integrator, ctx: &mut Ctx) -> Option<RunSection> {
    let motion = r.name("motion")?.parse::<Motion>().ok()?;
    let dt = r.float("dt");
    let steps = r.int("steps");
    let sample_every = r.int("sample_every");
    match (steps, sample_every, r.get("sample_every")) {
        (Some(steps), Some(every), Some(v)) if every > steps => {
            ctx.report(
                r.dotted("sample_every"),
                &v.origin,
                format!("sample_every = {every} is larger than steps = {steps}, so no sample would be taken"),
                Some(format!("make {} at most {} ({steps})", r.dotted("sample_every"), r.dotted("steps"))),
            );
        }
        _ => {}
    }
    if let (Some(steps), Some(dt), Some(v)) = (steps, dt, r.get("dt")) {
        let t = steps as f64 * dt;
        if !t.is_finite() {
            ctx.report(
                r.dotted("dt"),
                &v.origin,
                format!(
                    "the run length steps × dt = {steps} × {} is not a finite time",
                    fmt_number(dt)
                ),
                Some("reduce run.dt or run.steps".to_owned()),
            );
            return None;
        }
    }
    let params = RunParams {
        motion,
        dt: dt?,
        seed: u64::try_from(r.int("seed")?).ok()?,
        integrator,
        solute_integrator: r
            .name("solute_integrator")?
            .parse::<SoluteIntegrator>()
            .ok()?,
    };
    Some(RunSection {
        params,
        dt: params.dt,
        equilibration_steps: u64::try_from(r.int("equilibration_steps")?).ok()?,
        steps: u64::try_from(steps?).ok()?,
        sample_every: u64::try_from(sample_every?).ok()?,
    })
}

/// The cross-checks that involve particle motion: thermal velocities need moving particles, and
/// moving particles need a real pair noise (5η/3 − ζ ≥ 0) and a neighbour-list cutoff (largest
/// support + skin) that fits in every periodic box length.
fn flow_checks(
    s: &Sections,
    sim_box: Option<&SimBox>,
    lattices: Option<&[Option<LatticeSpec>]>,
    neighbour: Option<&NeighbourParams>,
    ctx: &mut Ctx,
) {
    let Some(motion) = s.motion() else {
        return;
    };
    let motion_given = s.motion_given();
    if motion == "fixed" {
        if let Some(f) = &s.fluid
            && let (Some(g), Some(v)) = (f.floats3("body_force"), f.get("body_force"))
        {
            no_effect_when_fixed(&f.dotted("body_force"), g, &v.origin, motion_given, ctx);
        }
        for lv in s.lattices.iter().flatten() {
            // Walls: thermal velocities are reported as not allowed at all (walls::).
            if lv.name("kind") == Some("wall") {
                if let (Some(u), Some(v)) = (lv.floats3("wall_velocity"), lv.get("wall_velocity")) {
                    no_effect_when_fixed(
                        &lv.dotted("wall_velocity"),
                        u,
                        &v.origin,
                        motion_given,
                        ctx,
                    );
                }
                continue;
            }
            let Some(v) = lv
                .get("velocity")
                .filter(|_| lv.name("velocity") == Some("thermal"))
            else {
                continue;
            };
            ctx.report(
                lv.dotted("velocity"),
                &v.origin,
                format!(
                    "{} = \"thermal\" has no effect with run.motion = \"fixed\"{}: fixed particles \
                     never move, so their velocities would be ignored",
                    lv.dotted("velocity"),
                    if motion_given { "" } else { " (the default)" }
                ),
                Some(format!(
                    "set run.motion = \"moving\" for a flow, or {} = \"zero\"",
                    lv.dotted("velocity")
                )),
            );
        }
        return;
    }
    if let Some(f) = &s.fluid
        && let (Some(eta), Some(zeta), Some(zv)) = (
            f.float("shear_viscosity"),
            f.float("bulk_viscosity"),
            f.get("bulk_viscosity"),
        )
        // The engine's a = 5η/3 − ζ, computed the same way.
        && 5.0 * eta / 3.0 - zeta < 0.0
    {
        ctx.report(
            f.dotted("bulk_viscosity"),
            &zv.origin,
            format!(
                "fluid.bulk_viscosity = {} exceeds 5/3 of fluid.shear_viscosity = {}; the pair \
                         noise needs 5η/3 − ζ ≥ 0 (MODEL §5), here 5η/3 − ζ = {}",
                fmt_number(zeta),
                fmt_number(eta),
                approx(5.0 * eta / 3.0 - zeta, Round::Nearest)
            ),
            Some(format!(
                "make fluid.bulk_viscosity at most {} or fluid.shear_viscosity at least {}",
                approx(5.0 * eta / 3.0, Round::Down),
                approx(3.0 * zeta / 5.0, Round::Up)
            )),
        );
    }
    let (Some(b), Some(ls), Some(nb), Some(bv)) = (sim_box, lattices, neighbour, &s.boxs) else {
        return;
    };
    let Some((support, li)) = largest_support(ls) else {
        return;
    };
    let tol = schema::GEOMETRY_TOLERANCE;
    let cutoff = support + nb.skin;
    let skin_given = s
        .neighbour
        .as_ref()
        .and_then(|n| n.get("skin"))
        .is_some_and(|v| v.origin != Origin::Implicit);
    for k in 0..3 {
        // A support longer than the box is reported by the geometry checks already.
        if !b.periodic[k] || b.lengths[k] + tol < support || b.lengths[k] + tol >= cutoff {
            continue;
        }
        let origin = bv
            .get("lengths")
            .map_or(Origin::Implicit, |v| v.elem(k).clone());
        ctx.report(
            format!("box.lengths.{k}"),
            &origin,
            format!(
                "box.lengths.{k} = {} is shorter than the neighbour-list cutoff of moving particles, \
                 2h + skin = {} + {} = {} (the largest kernel support, of lattice.{li}, plus \
                 neighbour.skin{})",
                fmt_number(b.lengths[k]),
                approx(support, Round::Nearest),
                approx(nb.skin, Round::Nearest),
                approx(cutoff, Round::Nearest),
                if skin_given { "" } else { ", derived as 2h/10" }
            ),
            Some(format!(
                "enlarge box.lengths.{k} to at least {}, reduce neighbour.skin to at most {}, or \
                 reduce lattice.{li}.smoothing_length",
                approx(cutoff, Round::Up),
                approx((b.lengths[k] - support).max(0.0), Round::Down)
            )),
        );
    }
}

/// The distance from a particle of lattice `l` to its nearest neighbour in the same lattice
/// (along the axes with more than one cell; within a cell for bcc), or `None` for a lattice of
/// one simple-cubic particle.
fn nearest_neighbour_distance(l: &LatticeSpec) -> Option<f64> {
    let a = l.spacing();
    let along = (0..3)
        .filter(|&k| l.cells[k] > 1)
        .map(|k| a[k])
        .fold(f64::INFINITY, f64::min);
    let within = match l.arrangement {
        Arrangement::SimpleCubic => f64::INFINITY,
        // (¼, ¼, ¼) to (¾, ¾, ¾) of the cell.
        Arrangement::Bcc => 0.5 * a.iter().map(|x| x * x).sum::<f64>().sqrt(),
    };
    let nn = along.min(within);
    nn.is_finite().then_some(nn)
}

/// Lattices inside the box, not overlapping, and kernel support within periodic box lengths.
fn geometry_checks(
    b: &SimBox,
    bv: &Values,
    lattices: &[Option<LatticeSpec>],
    lvals: &[Values],
    ctx: &mut Ctx,
) {
    let tol = schema::GEOMETRY_TOLERANCE;
    let box_text = format!(
        "[0, {}) × [0, {}) × [0, {})",
        fmt_number(b.lengths[0]),
        fmt_number(b.lengths[1]),
        fmt_number(b.lengths[2])
    );
    let lengths_val = bv.get("lengths");
    for (l, lv) in lattices.iter().zip(lvals) {
        let Some(l) = l else { continue };
        for k in 0..3 {
            if l.lo[k] < -tol {
                let origin = lv.get("lo").map_or(Origin::Implicit, |v| v.elem(k).clone());
                ctx.report(
                    lv.dotted("lo"),
                    &origin,
                    format!(
                        "lo[{k}] = {} is outside the box {box_text}",
                        fmt_number(l.lo[k])
                    ),
                    Some(format!(
                        "lattices must lie inside the box: make {}[{k}] >= 0",
                        lv.dotted("lo")
                    )),
                );
            }
            if l.hi[k] > b.lengths[k] + tol {
                let origin = lv.get("hi").map_or(Origin::Implicit, |v| v.elem(k).clone());
                ctx.report(
                    lv.dotted("hi"),
                    &origin,
                    format!(
                        "hi[{k}] = {} exceeds box.lengths[{k}] = {}; the lattice must lie inside the box {box_text}",
                        fmt_number(l.hi[k]),
                        fmt_number(b.lengths[k])
                    ),
                    Some(format!("reduce {}[{k}] or enlarge box.lengths[{k}]", lv.dotted("hi"))),
                );
            }
        }
        let support = 2.0 * l.smoothing_length;
        if let Some(nn) = nearest_neighbour_distance(l)
            && support <= nn
        {
            let origin = lv
                .get("smoothing_length")
                .map_or(Origin::Implicit, |v| v.origin.clone());
            let spacing = l.spacing().into_iter().fold(0.0, f64::max);
            ctx.report(
                lv.dotted("smoothing_length"),
                &origin,
                format!(
                    "the kernel support 2h = {} does not reach the nearest particle of the \
                     lattice ({} away), so no particle would see another",
                    fmt_number(support),
                    approx(nn, Round::Nearest)
                ),
                Some(format!(
                    "SPH needs a few neighbours within 2h: set {} to about {} × the lattice \
                     spacing ({}), the default when the key is left out",
                    lv.dotted("smoothing_length"),
                    fmt_number(schema::DEFAULT_H_OVER_SPACING),
                    approx(schema::DEFAULT_H_OVER_SPACING * spacing, Round::Nearest)
                )),
            );
        }
        if let Some(k) = (0..3).find(|&k| b.periodic[k] && support > b.lengths[k] + tol) {
            let given = lv
                .get("smoothing_length")
                .is_some_and(|v| v.origin != Origin::Implicit);
            let origin = lengths_val.map_or(Origin::Implicit, |v| v.elem(k).clone());
            ctx.report(
                "box.lengths",
                &origin,
                format!(
                    "box.lengths[{k}] = {} is shorter than the kernel support 2h = {} of {}",
                    fmt_number(b.lengths[k]),
                    fmt_number(support),
                    lv.prefix
                ),
                Some(format!(
                    "enlarge the box or reduce smoothing_length ({}.smoothing_length = {}{}); a periodic box must be at least 2h long",
                    lv.prefix,
                    fmt_number(l.smoothing_length),
                    if given { "" } else { ", derived as 1.2 × the lattice spacing" }
                )),
            );
        }
    }
    for j in 0..lattices.len() {
        for i in 0..j {
            let (Some(a), Some(c)) = (&lattices[i], &lattices[j]) else {
                continue;
            };
            let lo: [f64; 3] = std::array::from_fn(|k| a.lo[k].max(c.lo[k]));
            let hi: [f64; 3] = std::array::from_fn(|k| a.hi[k].min(c.hi[k]));
            if (0..3).all(|k| hi[k] - lo[k] > tol) {
                let origin = lvals[j]
                    .get("lo")
                    .map_or(Origin::Implicit, |v| v.origin.clone());
                ctx.report(
                    lvals[j].prefix.clone(),
                    &origin,
                    format!(
                        "{} overlaps {}: both fill [{}, {}) × [{}, {}) × [{}, {})",
                        lvals[j].prefix,
                        lvals[i].prefix,
                        fmt_number(lo[0]),
                        fmt_number(hi[0]),
                        fmt_number(lo[1]),
                        fmt_number(hi[1]),
                        fmt_number(lo[2]),
                        fmt_number(hi[2])
                    ),
                    Some(format!(
                        "lattices may touch but not share volume; move {}.lo or {}.hi",
                        lvals[j].prefix, lvals[i].prefix
                    )),
                );
            }
        }
    }
}

/// The total number of particles must stay within `MAX_PARTICLES`.
fn count_check(lattices: &[Option<LatticeSpec>], ctx: &mut Ctx) {
    let mut total: u128 = 0;
    for l in lattices.iter().flatten() {
        let n = l
            .cells
            .iter()
            .try_fold(l.arrangement.basis().len() as u128, |acc, &c| {
                acc.checked_mul(c as u128)
            });
        total = n.and_then(|n| total.checked_add(n)).unwrap_or(u128::MAX);
    }
    if total > u128::from(schema::MAX_PARTICLES) {
        let shown = if total == u128::MAX {
            "more than 10^38".to_owned()
        } else {
            total.to_string()
        };
        ctx.report(
            "lattice",
            &Origin::Implicit,
            format!(
                "the lattices hold {shown} particles; at most {} are supported",
                schema::MAX_PARTICLES
            ),
            Some("reduce lattice.N.cells".to_owned()),
        );
    }
}

/// The effective configuration as TOML, every key of the schema with its value after defaults,
/// derived values and overrides; loading it again gives the same run.
fn resolved_text(s: &Sections) -> String {
    let mut out =
        String::from("# Effective configuration: defaults filled in, overrides applied.\n");
    let emit = |out: &mut String, v: &Values, section: &str| {
        for k in schema::keys_of(section) {
            if let Some(val) = v.get(k.key) {
                out.push_str(&format!("{} = {}\n", k.key, val.tv.to_toml()));
            }
        }
    };
    for sec in schema::SECTIONS {
        match sec.kind {
            SectionKind::Root => emit(&mut out, &s.root, ""),
            SectionKind::Table { .. } => {
                let Some(v) = s.table(sec.name) else { continue };
                out.push_str(&format!("\n[{}]\n", sec.name));
                emit(&mut out, v, sec.name);
                // Inline sub-tables belong to the parent's keys; the others follow as
                // `[parent.child]` sections.
                for c in schema::children_of(sec.name) {
                    let (Some(cv), SectionKind::Sub { inline: true, .. }) =
                        (s.table(c.name), c.kind)
                    else {
                        continue;
                    };
                    let pairs: Vec<String> = schema::keys_of(c.name)
                        .filter_map(|k| {
                            cv.get(k.key)
                                .map(|v| format!("{} = {}", k.key, v.tv.to_toml()))
                        })
                        .collect();
                    out.push_str(&format!("{} = {{ {} }}\n", c.local(), pairs.join(", ")));
                }
                for c in schema::children_of(sec.name) {
                    let (Some(cv), SectionKind::Sub { inline: false, .. }) =
                        (s.table(c.name), c.kind)
                    else {
                        continue;
                    };
                    out.push_str(&format!("\n[{}]\n", c.name));
                    emit(&mut out, cv, c.name);
                }
            }
            SectionKind::Sub { .. } => {}
            SectionKind::Tables { .. } => {
                for v in s.tables(sec.name).into_iter().flatten() {
                    out.push_str(&format!("\n[[{}]]\n", sec.name));
                    emit(&mut out, v, sec.name);
                }
            }
        }
    }
    out
}
