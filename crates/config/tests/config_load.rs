//! Loading configurations: the values that reach `SimSpec`, defaults, derived values, overrides,
//! the resolved text, and how problems are collected and reported.

use mesomix_config::{ConfigError, RunConfig, load_file, load_str, parse_overrides};
use mesomix_config::{Event, EventTime, ProfileSpec};
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::spec::{
    Action, BoundsPolicy, Entropy, Eos, EosKind, InitialVelocity, Integrator, Mobility, Motion,
    NeighbourParams, Scheme, WallGuard, WallSpec,
};

const MINIMAL: &str = "version = 1
[box]
lengths = [25, 25, 25]
[[lattice]]
lo = [0, 0, 0]
hi = [25, 25, 25]
cells = [8, 8, 8]
mass = 25
phi = 0.25
[run]
dt = 0.01
steps = 100
";

fn load(text: &str, args: &[&str]) -> Result<RunConfig, ConfigError> {
    let args: Vec<String> = args.iter().map(|s| (*s).to_owned()).collect();
    load_str(text, &parse_overrides(&args)?)
}

fn problems(text: &str, args: &[&str]) -> Vec<String> {
    load(text, args)
        .expect_err("should fail")
        .problems
        .iter()
        .map(|p| format!("{}: {}", p.key, p.message))
        .collect()
}

#[test]
fn defaults_fill_everything_not_given() {
    let c = load(MINIMAL, &[]).unwrap();
    let s = &c.sim;
    assert_eq!(s.sim_box.lengths, [25.0; 3]);
    assert_eq!(s.sim_box.periodic, [true; 3]);
    assert_eq!(s.kernel, KernelKind::CubicSpline);
    assert_eq!(s.fluid.temperature, 1.0);
    assert_eq!(s.fluid.molecule_mass, 1.0);
    assert_eq!(s.fluid.diffusivity, 1.0);
    let sol = s.solute.unwrap();
    assert_eq!(sol.scheme, Scheme::Generic);
    assert_eq!(sol.entropy, Entropy::Binomial);
    assert_eq!(sol.mobility, Mobility::Harmonic);
    assert_eq!(sol.bounds, BoundsPolicy::Substep { max_depth: 30 });
    assert_eq!(s.run.motion, Motion::Fixed);
    assert_eq!(c.plan.equilibration_steps, 0);
    assert_eq!(c.plan.sample_every, 10);
    assert_eq!(s.run.seed, 1);
    assert_eq!(c.output.histogram_bins, 60);
    let l = &s.lattices[0];
    assert_eq!(l.cells, [8, 8, 8]);
    assert_eq!(l.mass, 25.0);
    assert_eq!(l.alternate_mass, None);
    // Derived h = 1.2 × spacing = 1.2 × 25/8.
    assert!((l.smoothing_length - 3.75).abs() < 1e-12);
    // Flow keys.
    assert_eq!(l.velocity, InitialVelocity::Zero);
    assert_eq!(
        (s.fluid.shear_viscosity, s.fluid.bulk_viscosity),
        (0.0, 0.0)
    );
    assert_eq!(s.fluid.eos, Eos::default());
    assert_eq!(s.run.integrator, Integrator::GrootWarren { lambda: 0.5 });
    // Derived skin = 2h/10 = 0.75.
    assert_eq!(
        s.neighbour,
        NeighbourParams {
            skin: 0.75,
            sort_every: 20
        }
    );
}

/// The paper's Sec. IV case 2 at m = 100, with the flow keys written out.
const FLOW: &str = "version = 1
[box]
lengths = [50, 50, 50]
[fluid]
shear_viscosity = 1.967
bulk_viscosity = 0.966
[fluid.eos]
kind = \"linear\"
sound_speed = 5
[[lattice]]
lo = [0, 0, 0]
hi = [50, 50, 50]
cells = [10, 10, 10]
mass = 100
phi = 0.25
velocity = \"thermal\"
[run]
motion = \"moving\"
dt = 0.001
steps = 100
integrator = { kind = \"groot_warren\", lambda = 0.5 }
";

#[test]
fn flow_keys_reach_the_spec() {
    let c = load(FLOW, &[]).unwrap();
    let s = &c.sim;
    assert_eq!(s.run.motion, Motion::Moving);
    assert_eq!(s.fluid.shear_viscosity, 1.967);
    assert_eq!(s.fluid.bulk_viscosity, 0.966);
    assert_eq!(
        s.fluid.eos,
        Eos {
            kind: EosKind::Linear,
            sound_speed: 5.0,
            density: 0.8,
            background_pressure: 20.0,
            exponent: 7.0,
        }
    );
    assert_eq!(s.lattices[0].velocity, InitialVelocity::Thermal);
    assert_eq!(s.lattices[0].smoothing_length, 6.0);
    // Skin derived from the largest support 2h = 12.
    assert_eq!(s.neighbour.skin, 1.2);
    assert_eq!(s.neighbour.sort_every, 20);
    assert!(
        c.resolved.contains("\n[fluid.eos]\nkind = \"linear\"\nsound_speed = 5.0\ndensity = 0.8\nbackground_pressure = 20.0\n"),
        "{}",
        c.resolved
    );
    assert!(
        !c.resolved.contains("exponent"),
        "linear has no exponent: {}",
        c.resolved
    );
    assert!(
        c.resolved
            .contains("integrator = { kind = \"groot_warren\", lambda = 0.5 }\n"),
        "{}",
        c.resolved
    );
    assert!(
        c.resolved
            .contains("[neighbour]\nskin = 1.2\nsort_every = 20\n"),
        "{}",
        c.resolved
    );
    let again = load_str(&c.resolved, &[]).unwrap();
    assert_eq!(again.sim, c.sim);
    assert_eq!(again.resolved, c.resolved);
}

#[test]
fn derived_flow_defaults_follow_their_keys() {
    // Linear: p_b = c²ρ_0.
    let c = load(FLOW, &["fluid.eos.sound_speed=2", "fluid.eos.density=1.5"]).unwrap();
    assert_eq!(c.sim.fluid.eos.background_pressure, 6.0);
    // Tait: p_b = 0 and γ = 7 unless given; both written out.
    let c = load(FLOW, &["fluid.eos.kind=tait"]).unwrap();
    assert_eq!(c.sim.fluid.eos.kind, EosKind::Tait);
    assert_eq!(c.sim.fluid.eos.background_pressure, 0.0);
    assert_eq!(c.sim.fluid.eos.exponent, 7.0);
    assert!(c.resolved.contains("exponent = 7.0"), "{}", c.resolved);
    assert_eq!(load_str(&c.resolved, &[]).unwrap().sim, c.sim);
    let c = load(
        FLOW,
        &[
            "fluid.eos.kind=tait",
            "fluid.eos.exponent=1",
            "fluid.eos.background_pressure=-3",
        ],
    )
    .unwrap();
    assert_eq!(
        (
            c.sim.fluid.eos.exponent,
            c.sim.fluid.eos.background_pressure
        ),
        (1.0, -3.0)
    );
    // A given background pressure is kept with a linear EOS too.
    let c = load(FLOW, &["fluid.eos.background_pressure=0"]).unwrap();
    assert_eq!(c.sim.fluid.eos.background_pressure, 0.0);
    // The skin follows the largest support over all lattices, or is given.
    let two = FLOW.replace(
        "hi = [50, 50, 50]\ncells = [10, 10, 10]",
        "hi = [50, 50, 25]\ncells = [10, 10, 5]",
    );
    let c = load(
        &two,
        &["lattice.1={lo = [0, 0, 25], hi = [50, 50, 50], cells = [8, 8, 4], mass = 200, phi = 0.25, velocity = \"thermal\"}"],
    )
    .unwrap();
    // h = 1.2 × 6.25 = 7.5 for the coarse lattice: 2h/10 = 1.5.
    assert_eq!(c.sim.neighbour.skin, 1.5);
    let c = load(FLOW, &["neighbour.skin=0", "neighbour.sort_every=0"]).unwrap();
    assert_eq!(
        c.sim.neighbour,
        NeighbourParams {
            skin: 0.0,
            sort_every: 0
        }
    );
}

#[test]
fn sub_tables_accept_every_toml_form_and_overrides() {
    // Header form for the integrator, inline form for the EOS, dotted keys.
    let headers = FLOW
        .replace(
            "integrator = { kind = \"groot_warren\", lambda = 0.5 }\n",
            "[run.integrator]\nlambda = 0.65\n",
        )
        .replace(
            "[fluid.eos]\nkind = \"linear\"\nsound_speed = 5\n",
            "eos = { kind = \"tait\", exponent = 7 }\n",
        );
    let c = load(&headers, &[]).unwrap();
    assert_eq!(
        c.sim.run.integrator,
        Integrator::GrootWarren { lambda: 0.65 }
    );
    assert_eq!(c.sim.fluid.eos.kind, EosKind::Tait);
    let dotted = MINIMAL.replace(
        "steps = 100\n",
        "steps = 100\nmotion = \"moving\"\nintegrator.lambda = 0.7\n",
    ) + "[fluid]\neos.kind = \"tait\"\n";
    let c = load(&dotted, &[]).unwrap();
    assert_eq!(
        c.sim.run.integrator,
        Integrator::GrootWarren { lambda: 0.7 }
    );
    assert_eq!(c.sim.fluid.eos.kind, EosKind::Tait);
    // Overrides reach into sub-tables, creating them (and their parents) when needed.
    let c = load(
        MINIMAL,
        &[
            "fluid.eos.kind=tait",
            "run.integrator.lambda=0.65",
            "fluid.eos.sound_speed=10",
        ],
    )
    .unwrap();
    assert_eq!(c.sim.fluid.eos.kind, EosKind::Tait);
    assert_eq!(c.sim.fluid.eos.sound_speed, 10.0);
    assert_eq!(
        c.sim.run.integrator,
        Integrator::GrootWarren { lambda: 0.65 }
    );
    let c = load(
        FLOW,
        &[
            "run.integrator={lambda = 0.6}",
            "fluid.eos={kind = \"tait\"}",
            "lattice.0.velocity=zero",
        ],
    )
    .unwrap();
    assert_eq!(
        c.sim.run.integrator,
        Integrator::GrootWarren { lambda: 0.6 }
    );
    assert_eq!(c.sim.fluid.eos.sound_speed, 5.0);
    assert_eq!(c.sim.lattices[0].velocity, InitialVelocity::Zero);
}

#[test]
fn unknown_keys_in_sub_tables_name_their_dotted_path() {
    let text = FLOW.replace("sound_speed = 5", "sound_sped = 5");
    let e = load(&text, &[]).unwrap_err();
    assert_eq!(e.problems.len(), 1, "{e}");
    assert_eq!(e.problems[0].key, "fluid.eos.sound_sped");
    assert_eq!(e.problems[0].message, "unknown key `fluid.eos.sound_sped`");
    assert_eq!(
        e.problems[0].help.as_deref(),
        Some("did you mean `fluid.eos.sound_speed`?")
    );
    let text = FLOW.replace("lambda = 0.5", "lamda = 0.5");
    let e = load(&text, &[]).unwrap_err();
    assert_eq!(e.problems.len(), 1, "{e}");
    assert_eq!(e.problems[0].message, "unknown key `run.integrator.lamda`");
    assert_eq!(
        e.problems[0].help.as_deref(),
        Some("did you mean `run.integrator.lambda`?")
    );
    // A typo of the sub-table itself.
    let text = FLOW.replace("[fluid.eos]", "[fluid.eso]");
    let p = problems(&text, &[]);
    assert_eq!(p, ["fluid.eso: unknown key `fluid.eso`"]);
    assert_eq!(
        load(&text, &[]).unwrap_err().problems[0].help.as_deref(),
        Some("did you mean `fluid.eos`?")
    );
    // Overrides are checked against the sub-table's keys before loading.
    let args = ["fluid.eos.sound_sped=4".to_owned()];
    let e = parse_overrides(&args).unwrap_err();
    assert_eq!(
        e.problems[0].help.as_deref(),
        Some("did you mean `fluid.eos.sound_speed`?")
    );
    let args = [
        "run.integrator.lambda.0=1".to_owned(),
        "fluid.eos.0=1".to_owned(),
    ];
    let e = parse_overrides(&args).unwrap_err();
    assert!(e.problems[0].message.contains("has no `0`"), "{e}");
    assert!(e.problems[1].message.contains("not an array"), "{e}");
    let args = ["run.lambda=0.6".to_owned()];
    let e = parse_overrides(&args).unwrap_err();
    assert!(
        e.problems[0]
            .help
            .as_deref()
            .is_some_and(|h| h.contains("run.integrator.lambda")),
        "{e}"
    );
}

#[test]
fn flow_cross_checks_name_the_keys_and_values() {
    // 5η/3 − ζ < 0 with moving particles …
    let p = problems(FLOW, &["fluid.bulk_viscosity=3.5"]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].starts_with(
            "fluid.bulk_viscosity: fluid.bulk_viscosity = 3.5 exceeds 5/3 of fluid.shear_viscosity = 1.967; the pair noise needs 5η/3 − ζ ≥ 0"
        ),
        "{p:?}"
    );
    // … is fine for fixed particles, and the boundary 5η/3 = ζ is allowed.
    load(
        FLOW,
        &[
            "fluid.bulk_viscosity=3.5",
            "run.motion=fixed",
            "lattice.0.velocity=zero",
        ],
    )
    .unwrap();
    load(
        FLOW,
        &["fluid.shear_viscosity=0.6", "fluid.bulk_viscosity=1.0"],
    )
    .unwrap();
    // No viscosity at all is allowed with moving particles.
    load(FLOW, &["fluid.shear_viscosity=0", "fluid.bulk_viscosity=0"]).unwrap();
    // Thermal velocities need moving particles.
    let p = problems(FLOW, &["run.motion=fixed"]);
    assert_eq!(
        p,
        [
            "lattice.0.velocity: lattice.0.velocity = \"thermal\" has no effect with run.motion = \"fixed\": fixed particles never move, so their velocities would be ignored"
        ]
    );
    // The neighbour-list cutoff 2h + skin = 12 + 1.2 must fit in every periodic length …
    let p = problems(
        FLOW,
        &[
            "box.lengths=[50, 13, 50]",
            "lattice.0.hi=[50, 13, 50]",
            "lattice.0.smoothing_length=6",
        ],
    );
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].starts_with("box.lengths.1: box.lengths.1 = 13 is shorter than the neighbour-list cutoff of moving particles, 2h + skin = 12 + 1.2 = 13.2"),
        "{p:?}"
    );
    // … but not along a non-periodic axis, nor for fixed particles, nor with a smaller skin.
    for extra in ["box.periodic=[true, false, true]", "neighbour.skin=1"] {
        load(
            FLOW,
            &[
                "box.lengths=[50, 13, 50]",
                "lattice.0.hi=[50, 13, 50]",
                "lattice.0.smoothing_length=6",
                extra,
            ],
        )
        .unwrap();
    }
    load(
        FLOW,
        &[
            "box.lengths=[50, 13, 50]",
            "lattice.0.hi=[50, 13, 50]",
            "lattice.0.smoothing_length=6",
            "run.motion=fixed",
            "lattice.0.velocity=zero",
        ],
    )
    .unwrap();
    // A support longer than the box is reported once, by the support check.
    let p = problems(
        FLOW,
        &[
            "box.lengths=[50, 11, 50]",
            "lattice.0.hi=[50, 11, 50]",
            "lattice.0.smoothing_length=6",
        ],
    );
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].contains("shorter than the kernel support"), "{p:?}");
    // The Tait exponent is only for Tait.
    let p = problems(FLOW, &["fluid.eos.exponent=7"]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].contains("exponent only applies to kind = \"tait\""),
        "{p:?}"
    );
}

#[test]
fn every_value_reaches_the_spec() {
    let text = MINIMAL.replace(
        "[run]",
        "[run]\nmotion = \"moving\"\nseed = 7\nequilibration_steps = 5\nsample_every = 4",
    ) + "[fluid]\ntemperature = 2.0\nmolecule_mass = 0.5\ndiffusivity = 3\n\
           [concentration]\nscheme = \"paper\"\nentropy = \"stirling\"\nmobility = \"arithmetic\"\nbounds = \"stop\"\n\
           [kernel]\nkind = \"wendland_c2\"\n[output]\nhistogram_bins = 7\n";
    let c = load(&text, &[]).unwrap();
    let s = &c.sim;
    assert_eq!(s.kernel, KernelKind::WendlandC2);
    assert_eq!(
        (
            s.fluid.temperature,
            s.fluid.molecule_mass,
            s.fluid.diffusivity
        ),
        (2.0, 0.5, 3.0)
    );
    let sol = s.solute.unwrap();
    assert_eq!(sol.scheme, Scheme::Paper);
    assert_eq!(sol.entropy, Entropy::Stirling);
    assert_eq!(sol.mobility, Mobility::Arithmetic);
    assert_eq!(sol.bounds, BoundsPolicy::Stop);
    assert_eq!(sol.diffusivity, 3.0);
    assert_eq!(sol.molecule_mass, 0.5);
    assert_eq!(s.run.motion, Motion::Moving);
    assert_eq!(
        (s.run.seed, c.plan.equilibration_steps, c.plan.sample_every),
        (7, 5, 4)
    );
    assert_eq!(c.output.histogram_bins, 7);
}

#[test]
fn scheme_off_switches_the_solute_off() {
    let c = load(
        &format!("{MINIMAL}[concentration]\nscheme = \"off\"\n"),
        &[],
    )
    .unwrap();
    assert_eq!(c.sim.solute, None);
}

#[test]
fn lattices_with_phi_zero_or_one_are_fine() {
    load(MINIMAL, &["lattice.0.phi=0"]).unwrap();
    load(MINIMAL, &["lattice.0.phi=1"]).unwrap();
}

#[test]
fn overrides_apply_in_order_and_create_keys_the_schema_knows() {
    let c = load(
        MINIMAL,
        &[
            "run.steps=1000",
            "run.steps=2000",
            "lattice.0.phi=0.3",
            "kernel.kind=lucy",
            "box.lengths.2=50",
            "box.periodic=[true, true, false]",
            "lattice.0.smoothing_length=4",
            "run.seed=18446744",
        ],
    )
    .unwrap();
    assert_eq!(c.plan.steps, 2000);
    assert_eq!(c.sim.lattices[0].phi, 0.3);
    assert_eq!(c.sim.kernel, KernelKind::Lucy);
    assert_eq!(c.sim.sim_box.lengths, [25.0, 25.0, 50.0]);
    assert_eq!(c.sim.sim_box.periodic, [true, true, false]);
    assert_eq!(c.sim.lattices[0].smoothing_length, 4.0);
    assert_eq!(c.sim.run.seed, 18446744);
}

#[test]
fn an_override_can_append_a_whole_lattice() {
    let text = MINIMAL.replace(
        "hi = [25, 25, 25]\ncells = [8, 8, 8]",
        "hi = [25, 25, 12.5]\ncells = [8, 8, 4]",
    );
    let c = load(
        &text,
        &["lattice.1={lo = [0, 0, 12.5], hi = [25, 25, 25], cells = [4, 4, 2], mass = 200, phi = 0.25}"],
    )
    .unwrap();
    assert_eq!(c.sim.lattices.len(), 2);
    assert_eq!(c.sim.lattices[1].mass, 200.0);
}

#[test]
fn resolved_text_reloads_to_the_same_run() {
    let c = load(MINIMAL, &["run.steps=1234", "lattice.0.alternate_mass=50"]).unwrap();
    assert!(c.resolved.contains("steps = 1234"), "{}", c.resolved);
    assert!(c.resolved.contains("histogram_bins = 60"), "{}", c.resolved);
    assert!(
        c.resolved.contains("smoothing_length = 3.75"),
        "{}",
        c.resolved
    );
    assert!(
        c.resolved.contains("alternate_mass = 50.0"),
        "{}",
        c.resolved
    );
    let again = load_str(&c.resolved, &[]).unwrap();
    assert_eq!(again.sim, c.sim);
    assert_eq!(again.output, c.output);
    assert_eq!(again.resolved, c.resolved);
}

#[test]
fn all_problems_are_reported_at_once_in_source_order() {
    let text = MINIMAL
        .replace("dt = 0.01", "dt = -1")
        .replace("phi = 0.25", "phi = 2")
        .replace("[box]", "[box]\nlenghts = 1");
    let e = load(&text, &["run.seed=-1"]).unwrap_err();
    let keys: Vec<&str> = e.problems.iter().map(|p| p.key.as_str()).collect();
    assert_eq!(
        keys,
        ["box.lenghts", "lattice.0.phi", "run.dt", "run.seed"],
        "{e}"
    );
    // Located problems carry a span and a 1-based line/column; the override does not.
    let p = &e.problems[2];
    assert_eq!(&text[p.span.clone().unwrap()], "-1");
    assert_eq!(p.line_col, Some((12, 6)));
    assert!(e.problems[3].span.is_none() && e.problems[3].line_col.is_none());
    assert!(
        e.problems[3]
            .message
            .contains("from override `run.seed=-1`")
    );
}

#[test]
fn display_lists_every_problem_as_a_block() {
    let e = load(&MINIMAL.replace("dt = 0.01", "dt = 0"), &[]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "error: run.dt: must be > 0, found 0\n  --> 11:6\n  help: the paper uses 0.001 to 0.01"
    );
}

#[test]
fn render_points_at_the_value_like_rustc() {
    let text = MINIMAL.replace("steps = 100", "steps = \"many\"");
    let e = load(&text, &[]).unwrap_err();
    let r = e.problems[0].render("case.toml", &text);
    assert_eq!(
        r,
        "error: run.steps: expected an integer, found the string \"many\"\n\
         \x20 --> case.toml:12:9\n\
         \x20  |\n\
         12 | steps = \"many\"\n\
         \x20  |         ^^^^^^\n\
         \x20  = help: for example `steps = 100000`\n"
    );
}

#[test]
fn unknown_keys_suggest_the_closest_known_key() {
    let e = load(
        &MINIMAL.replace("steps = 100", "stpes = 100\nsteps = 100"),
        &[],
    )
    .unwrap_err();
    assert_eq!(e.problems.len(), 1);
    assert_eq!(e.problems[0].message, "unknown key `run.stpes`");
    assert_eq!(
        e.problems[0].help.as_deref(),
        Some("did you mean `run.steps`?")
    );
}

#[test]
fn integers_are_accepted_for_floats_but_not_the_reverse() {
    load(MINIMAL, &["run.dt=1"]).unwrap();
    let p = problems(MINIMAL, &["run.steps=100.0"]);
    assert_eq!(p.len(), 1);
    assert!(
        p[0].contains("expected an integer, found the float 100.0"),
        "{p:?}"
    );
}

#[test]
fn cross_checks_name_the_keys_and_values() {
    let p = problems(MINIMAL, &["run.sample_every=101"]);
    assert_eq!(
        p,
        [
            "run.sample_every: sample_every = 101 is larger than steps = 100, so no sample would be taken (from override `run.sample_every=101`)"
        ]
    );
    // Support 2h = 7.5 > box length 5 along z (periodic) …
    let p = problems(
        MINIMAL,
        &["box.lengths=[25, 25, 5]", "lattice.0.hi=[25, 25, 5]"],
    );
    assert!(
        p[0].contains(
            "box.lengths[2] = 5 is shorter than the kernel support 2h = 7.5 of lattice.0"
        ),
        "{p:?}"
    );
    // … but not along a non-periodic axis.
    load(
        MINIMAL,
        &[
            "box.lengths=[25, 25, 5]",
            "lattice.0.hi=[25, 25, 5]",
            "box.periodic=[true, true, false]",
        ],
    )
    .unwrap();
    // Lattices that only touch do not overlap.
    let two = MINIMAL.replace(
        "hi = [25, 25, 25]\ncells = [8, 8, 8]",
        "hi = [25, 25, 12.5]\ncells = [8, 8, 4]",
    );
    load(&two, &["lattice.1={lo = [0, 0, 12.5], hi = [25, 25, 25], cells = [8, 8, 4], mass = 25, phi = 0.5}"]).unwrap();
    // The tolerance on the box check is 1e-9.
    load(MINIMAL, &["lattice.0.hi=[25.0000000001, 25, 25]"]).unwrap();
    assert_eq!(
        problems(MINIMAL, &["lattice.0.hi=[25.001, 25, 25]"]).len(),
        1
    );
}

#[test]
fn a_syntax_error_is_one_problem_with_a_span() {
    let e = load("version = 1\n[run\n", &[]).unwrap_err();
    assert_eq!(e.problems.len(), 1);
    assert!(e.problems[0].span.is_some());
    assert_eq!(e.problems[0].line_col.map(|l| l.0), Some(2));
}

#[test]
fn bad_override_arguments_are_reported_together() {
    let args: Vec<String> = ["run.stpes=1", "bogus", "run.dt=1"]
        .iter()
        .map(|s| (*s).to_owned())
        .collect();
    let e = parse_overrides(&args).unwrap_err();
    assert_eq!(e.problems.len(), 2);
    assert_eq!(
        e.problems[0].help.as_deref(),
        Some("did you mean `run.steps`?")
    );
}

#[test]
fn an_unreadable_file_is_a_problem() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    let e = load_file(&missing, &[]).unwrap_err();
    assert_eq!(e.problems.len(), 1);
    assert!(
        e.problems[0]
            .message
            .contains("cannot read the configuration file")
    );
    let ok = dir.path().join("ok.toml");
    std::fs::write(&ok, MINIMAL).unwrap();
    assert_eq!(load_file(&ok, &[]).unwrap().plan.steps, 100);
}

#[test]
fn extreme_but_finite_numbers_give_problems_not_silence() {
    let p = problems(
        MINIMAL,
        &[
            "box.lengths=[1.7e308, 25, 25]",
            "lattice.0.hi=[1.7e308, 25, 25]",
            "lattice.0.cells=[1, 8, 8]",
        ],
    );
    assert!(
        p.iter().any(|m| m.contains("derived smoothing length")),
        "{p:?}"
    );
}

/// Load `text`, check that its resolved text reloads to the same run, and return it.
fn load_and_reload(text: &str, args: &[&str]) -> RunConfig {
    let c = load(text, args).unwrap_or_else(|e| panic!("{}", e.render("t.toml", text)));
    let again = load_str(&c.resolved, &[]).unwrap_or_else(|e| panic!("{e}\n{}", c.resolved));
    assert_eq!(again.sim, c.sim);
    assert_eq!(again.output, c.output);
    assert_eq!(again.resolved, c.resolved);
    c
}

const WALLS_SEC6: &str = include_str!("inputs/good/walls_sec6.toml");
const COUETTE: &str = include_str!("inputs/good/couette_poiseuille.toml");

#[test]
fn walls_events_and_profiles_reach_the_spec() {
    let c = load_and_reload(WALLS_SEC6, &[]);
    let s = &c.sim;
    let walls: Vec<Option<WallSpec>> = s.lattices.iter().map(|l| l.wall).collect();
    // Axis and planes derived: z is the only non-periodic axis; each wall touches a box face.
    assert_eq!(
        walls,
        [
            Some(WallSpec {
                axis: 2,
                plane: 15.0,
                fluid_side: 1.0,
                velocity: [0.0; 3],
            }),
            None,
            None,
            Some(WallSpec {
                axis: 2,
                plane: 215.0,
                fluid_side: -1.0,
                velocity: [0.0; 3],
            }),
        ]
    );
    // A wall's phi is its Dirichlet value; walls have lattice smoothing lengths like fluid.
    assert_eq!(s.lattices[3].phi, 0.4);
    assert_eq!(s.lattices[3].smoothing_length, 6.0);
    assert_eq!(
        (
            s.walls.beta_max_velocity,
            s.walls.beta_max_phi,
            s.walls.guard
        ),
        (10.0, 3.0, WallGuard::Reflect)
    );
    assert_eq!(
        c.plan.events,
        [Event {
            at: EventTime::Time(1.0),
            actions: vec![Action::WallPhi {
                lattice: 3,
                phi: 0.6
            }],
        }]
    );
    assert_eq!(s.fluid.body_force, [0.0; 3]);
    assert_eq!(
        c.output.profiles,
        [
            ProfileSpec {
                axis: 2,
                bins: 43,
                window: Some(10.0),
            },
            ProfileSpec {
                axis: 0,
                bins: 5,
                window: None,
            },
        ]
    );
    // Derived wall keys are written out; fluid lattices get none.
    assert!(
        c.resolved.contains(
            "[[lattice]]\nkind = \"wall\"\nlo = [0.0, 0.0, 0.0]\nhi = [50.0, 50.0, 15.0]\n\
             cells = [10, 10, 3]\narrangement = \"simple_cubic\"\nmass = 100.0\nphi = 0.4\n\
             smoothing_length = 6.0\n\
             velocity = \"zero\"\nwall_axis = \"z\"\nwall_plane = 15.0\n\
             wall_velocity = [0.0, 0.0, 0.0]\n"
        ),
        "{}",
        c.resolved
    );
    assert!(
        c.resolved.contains("wall_plane = 215.0\n"),
        "{}",
        c.resolved
    );
    assert_eq!(c.resolved.matches("wall_axis").count(), 2, "{}", c.resolved);
    assert!(
        c.resolved
            .contains("\n[[event]]\nat_time = 1.0\nset = { \"lattice.3.phi\" = 0.6 }\n"),
        "{}",
        c.resolved
    );
    assert!(
        c.resolved.contains(
            "\n[[profile]]\naxis = \"z\"\nbins = 43\nwindow = 10.0\n\n[[profile]]\naxis = \"x\"\nbins = 5\n"
        ),
        "{}",
        c.resolved
    );
}

#[test]
fn moving_walls_body_force_and_events_in_order() {
    let c = load_and_reload(COUETTE, &[]);
    let s = &c.sim;
    assert_eq!(s.run.motion, Motion::Moving);
    assert_eq!(s.fluid.body_force, [0.001, 0.0, 0.0]);
    let w0 = s.lattices[0].wall.unwrap();
    let w2 = s.lattices[2].wall.unwrap();
    assert_eq!((w0.axis, w0.plane, w0.fluid_side), (2, 15.0, 1.0));
    assert_eq!(w0.velocity, [-0.5, 0.0, 0.0]);
    assert_eq!((w2.axis, w2.plane, w2.fluid_side), (2, 75.0, -1.0));
    assert_eq!(w2.velocity, [0.5, 0.0, 0.0]);
    assert_eq!(
        (
            s.walls.beta_max_velocity,
            s.walls.beta_max_phi,
            s.walls.guard
        ),
        (1.5, 1.5, WallGuard::Stop)
    );
    // Unquoted dotted keys in `set` are nested tables; the actions keep the source order.
    assert_eq!(
        c.plan.events,
        [Event {
            at: EventTime::Step(500),
            actions: vec![
                Action::BodyForce([0.0; 3]),
                Action::WallVelocity {
                    lattice: 2,
                    velocity: [1.0, 0.0, 0.0]
                },
            ],
        }]
    );
    assert!(
        c.resolved.contains(
            "set = { \"fluid.body_force\" = [0.0, 0.0, 0.0], \"lattice.2.wall_velocity\" = [1.0, 0.0, 0.0] }\n"
        ),
        "{}",
        c.resolved
    );
}

#[test]
fn without_walls_events_or_profiles_the_new_keys_have_defaults() {
    let c = load_and_reload(MINIMAL, &[]);
    assert_eq!(c.sim.lattices[0].wall, None);
    assert_eq!(
        (
            c.sim.walls.beta_max_velocity,
            c.sim.walls.beta_max_phi,
            c.sim.walls.guard
        ),
        (10.0, 3.0, WallGuard::Reflect)
    );
    assert!(c.plan.events.is_empty());
    assert!(c.output.profiles.is_empty());
    assert_eq!(c.sim.fluid.body_force, [0.0; 3]);
    assert!(
        c.resolved.contains(
            "\n[walls]\nbeta_max_velocity = 10.0\nbeta_max_phi = 3.0\nrepulsion_range = 0.0\nrepulsion_energy = 10.0\nguard = \"reflect\"\n"
        ),
        "{}",
        c.resolved
    );
    assert!(c.resolved.contains("body_force = [0.0, 0.0, 0.0]\n"));
    assert!(c.resolved.contains("[[lattice]]\nkind = \"fluid\"\n"));
    assert!(!c.resolved.contains("wall_"), "{}", c.resolved);
    assert!(!c.resolved.contains("[[event]]") && !c.resolved.contains("[[profile]]"));
    // Empty arrays of events and profiles are fine too.
    let c = load_and_reload(&format!("event = []\nprofile = []\n{MINIMAL}"), &[]);
    assert!(c.plan.events.is_empty() && c.output.profiles.is_empty());
}

/// MINIMAL split in two lattices along a non-periodic z, meeting at z = 12.5.
fn two_layers() -> String {
    MINIMAL
        .replace(
            "lengths = [25, 25, 25]",
            "lengths = [25, 25, 25]\nperiodic = [true, true, false]",
        )
        .replace(
            "hi = [25, 25, 25]\ncells = [8, 8, 8]",
            "hi = [25, 25, 12.5]\ncells = [8, 8, 4]",
        )
        + "[[lattice]]\nlo = [0, 0, 12.5]\nhi = [25, 25, 25]\ncells = [8, 8, 4]\nmass = 25\nphi = 0.5\n"
}

#[test]
fn overrides_reach_walls_events_and_profiles() {
    let c = load_and_reload(
        &two_layers(),
        &[
            "lattice.0.kind=wall",
            "lattice.0.phi=0.75",
            "walls.beta_max_phi=1.5",
            "walls.guard=stop",
            "event.0.at_step=10",
            "event.0.set.lattice.0.phi=0.9",
            "event.1={at_time = 0.5, set = { \"lattice.0.phi\" = 0.1 }}",
            "profile.0.axis=z",
            "profile.0.bins=4",
            "profile.1={axis = \"y\", window = 0.1}",
        ],
    );
    let s = &c.sim;
    assert_eq!(
        s.lattices[0].wall,
        Some(WallSpec {
            axis: 2,
            plane: 12.5,
            fluid_side: 1.0,
            velocity: [0.0; 3],
        })
    );
    assert_eq!(s.lattices[0].phi, 0.75);
    assert_eq!(s.lattices[1].wall, None);
    assert_eq!(
        (
            s.walls.beta_max_velocity,
            s.walls.beta_max_phi,
            s.walls.guard
        ),
        (10.0, 1.5, WallGuard::Stop)
    );
    assert_eq!(
        c.plan.events,
        [
            Event {
                at: EventTime::Step(10),
                actions: vec![Action::WallPhi {
                    lattice: 0,
                    phi: 0.9
                }],
            },
            Event {
                at: EventTime::Time(0.5),
                actions: vec![Action::WallPhi {
                    lattice: 0,
                    phi: 0.1
                }],
            },
        ]
    );
    assert_eq!(
        c.output.profiles,
        [
            ProfileSpec {
                axis: 2,
                bins: 4,
                window: None,
            },
            ProfileSpec {
                axis: 1,
                bins: 32,
                window: Some(0.1),
            },
        ]
    );
    // The lattice can be turned back into fluid, and a moving run takes a body force.
    let c = load_and_reload(
        &two_layers(),
        &[
            "run.motion=moving",
            "fluid.body_force=[0, 0.5, 0]",
            "lattice.1.kind=wall",
            "lattice.1.wall_velocity=[1, 2, 0]",
        ],
    );
    assert_eq!(c.sim.fluid.body_force, [0.0, 0.5, 0.0]);
    let w = c.sim.lattices[1].wall.unwrap();
    assert_eq!(
        (w.plane, w.fluid_side, w.velocity),
        (12.5, -1.0, [1.0, 2.0, 0.0])
    );
}

#[test]
fn wall_axis_and_plane_can_be_given() {
    // Non-periodic along x and z: the axis must be given; the wall touches x = L, so its plane
    // is derived as its lo face, with the fluid below.
    let text = "version = 1
[box]
lengths = [40, 20, 20]
periodic = [false, true, false]
[[lattice]]
lo = [0, 0, 0]
hi = [25, 20, 20]
cells = [10, 8, 8]
mass = 25
phi = 0.25
[[lattice]]
kind = \"wall\"
wall_axis = \"x\"
lo = [25, 0, 0]
hi = [40, 20, 20]
cells = [6, 8, 8]
mass = 25
phi = 1
[run]
dt = 0.01
steps = 100
";
    let c = load_and_reload(text, &[]);
    let w = c.sim.lattices[1].wall.unwrap();
    assert_eq!((w.axis, w.plane, w.fluid_side), (0, 25.0, -1.0));
    assert!(c.resolved.contains("wall_plane = 25.0\n"), "{}", c.resolved);
    // A given plane beyond the wall's face (a gap to the fluid) is accepted.
    let c = load_and_reload(
        &text.replace("lo = [25, 0, 0]", "lo = [26, 0, 0]"),
        &["lattice.1.wall_plane=25.5", "lattice.1.cells=[6, 8, 8]"],
    );
    let w = c.sim.lattices[1].wall.unwrap();
    assert_eq!((w.plane, w.fluid_side), (25.5, -1.0));
    // Normal to z, the wall spans the box from z = 0, so its plane is its hi face; the fluid lies
    // beside it in x (no overlap in the other axes), so it is not on the wall's side.
    let c = load_and_reload(text, &["lattice.1.wall_axis=z"]);
    let w = c.sim.lattices[1].wall.unwrap();
    assert_eq!((w.axis, w.plane, w.fluid_side), (2, 20.0, 1.0));
    // A fluid above the wall (overlapping it in x and y) must not reach below its plane.
    let above = [
        "lattice.1.wall_axis=z",
        "box.lengths=[40, 20, 40]",
        "lattice.0={lo = [0, 0, 20], hi = [40, 20, 40], cells = [16, 8, 8], mass = 25, phi = 0.25}",
        "lattice.1.lo=[0, 0, 0]",
        "lattice.1.cells=[16, 8, 8]",
    ];
    let c = load_and_reload(text, &above);
    let w = c.sim.lattices[1].wall.unwrap();
    assert_eq!((w.axis, w.plane, w.fluid_side), (2, 20.0, 1.0));
    let p = problems(
        text,
        &[above.as_slice(), &["lattice.1.wall_plane=25"]].concat(),
    );
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].starts_with(
            "lattice.0: the fluid lattice.0 reaches z = 20, past the plane z = 25 of the wall lattice.1"
        ),
        "{p:?}"
    );
    let p = problems(
        text,
        &[above.as_slice(), &["lattice.1.wall_plane=10"]].concat(),
    );
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].starts_with(
            "lattice.1.wall_plane: lattice.1.wall_plane = 10 lies inside the wall lattice.1"
        ),
        "{p:?}"
    );
}

#[test]
fn events_fire_only_within_the_run() {
    let base = two_layers();
    let wall = ["lattice.0.kind=wall", "run.equilibration_steps=50"];
    // The run lasts (50 + 100) steps × 0.01 = 1.5.
    let ok = |extra: &[&str]| {
        let args: Vec<&str> = wall.iter().chain(extra).copied().collect();
        load_and_reload(&base, &args)
    };
    let bad = |extra: &[&str]| {
        let args: Vec<&str> = wall.iter().chain(extra).copied().collect();
        problems(&base, &args)
    };
    ok(&["event.0.at_step=149", "event.0.set.lattice.0.phi=0.5"]);
    ok(&["event.0.at_time=1.49", "event.0.set.lattice.0.phi=0.5"]);
    ok(&["event.0.at_time=0", "event.0.set.lattice.0.phi=0"]);
    let p = bad(&["event.0.at_step=150", "event.0.set.lattice.0.phi=0.5"]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].contains("step equilibration_steps + steps = 50 + 100 = 150"),
        "{p:?}"
    );
    let p = bad(&["event.0.at_time=1.5", "event.0.set.lattice.0.phi=0.5"]);
    assert!(p[0].contains("(50 + 100) × 0.01 = 1.5"), "{p:?}");
    let p = bad(&["event.0.at_step=1.5", "event.0.set.lattice.0.phi=0.5"]);
    assert!(p[0].contains("expected an integer"), "{p:?}");
    // Event values are checked like the keys they name.
    let p = bad(&[
        "event.0.at_step=1",
        "event.0.set={\"lattice.0.phi\" = \"high\"}",
    ]);
    assert_eq!(
        p,
        [
            "event.0.set.lattice.0.phi: expected a float, found the string \"high\" (from override `event.0.set={\"lattice.0.phi\" = \"high\"}`)"
        ]
    );
    let p = bad(&["event.0.at_step=1", "event.0.set={}"]);
    assert!(p[0].contains("event.0.set changes nothing"), "{p:?}");
    let p = bad(&[
        "event.0.at_step=1",
        "event.0.set.lattice.0.wall_velocity=[1, 0, 0]",
    ]);
    assert!(
        p[0].contains("has no effect with run.motion = \"fixed\""),
        "{p:?}"
    );
}

#[test]
fn profile_windows_hold_at_least_one_sample() {
    // dt × sample_every = 0.01 × 10 = 0.1.
    load_and_reload(MINIMAL, &["profile.0.axis=x", "profile.0.window=0.1"]);
    let p = problems(MINIMAL, &["profile.0.axis=x", "profile.0.window=0.099"]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].contains("shorter than the sampling interval"), "{p:?}");
    let p = problems(MINIMAL, &["profile.0.window=1"]);
    assert_eq!(p, ["profile.0.axis: missing required key `profile.0.axis`"]);
}

#[test]
fn wall_problems_are_all_reported_at_once() {
    let text = two_layers();
    let p = problems(
        &text,
        &[
            "lattice.0.kind=wall",
            "lattice.0.wall_velocity=[0, 0, 1]",
            "lattice.1.wall_plane=3",
            "fluid.body_force=[1, 0, 0]",
            "walls.beta_max_velocity=0",
            "event.0.at_time=0.1",
            "event.0.set.lattice.1.phi=0.5",
            "profile.0.axis=w",
        ],
    );
    let keys: Vec<&str> = p.iter().map(|m| m.split(':').next().unwrap()).collect();
    let mut sorted = keys.clone();
    sorted.sort();
    assert_eq!(
        sorted,
        [
            "event.0.set.lattice.1.phi",
            "fluid.body_force",
            "lattice.0.wall_velocity",
            "lattice.0.wall_velocity",
            "lattice.1.wall_plane",
            "profile.0.axis",
            "walls.beta_max_velocity",
        ],
        "{p:#?}"
    );
}

const SEC5_MULTISCALE: &str = include_str!("inputs/good/sec5_multiscale.toml");

#[test]
fn multiscale_keys_reach_the_spec() {
    use mesomix_engine::spec::{InterfaceSpec, SmoothingParams};
    let c = load_and_reload(SEC5_MULTISCALE, &[]);
    let s = &c.sim;
    assert_eq!(s.sim_box.lengths, [50.0, 50.0, 100.0]);
    assert_eq!(s.sim_box.periodic, [true; 3]);
    assert_eq!(s.run.motion, Motion::Moving);
    assert_eq!(
        s.smoothing,
        SmoothingParams {
            variable: true,
            h0: 1.2,
            grad_h: true,
            fixed_point_iterations: 0,
        }
    );
    // Fine m = 100 at spacing 5 (h = 6) below z = 50, coarse m = 200 at spacing 6.25 (h = 7.5).
    let l: Vec<(f64, [usize; 3], f64)> = s
        .lattices
        .iter()
        .map(|l| (l.mass, l.cells, l.smoothing_length))
        .collect();
    assert_eq!(l, [(100.0, [10; 3], 6.0), (200.0, [8; 3], 7.5)]);
    assert_eq!(
        s.interfaces,
        [
            // Defaults: widths [3, 3, 3], split 2, Boltzmann placement among 32 candidates.
            InterfaceSpec::paper(2, 54.5, true, 100.0).boltzmann(32),
            InterfaceSpec::paper(2, 4.5, false, 100.0).boltzmann(32),
        ]
    );
    assert!(s.interfaces.iter().all(|f| f.coarse_mass() == 200.0));
    assert!(
        c.resolved
            .contains("\n[smoothing]\nvariable = true\nh0 = 1.2\n"),
        "{}",
        c.resolved
    );
    assert!(
        c.resolved.contains(
            "\n[[interface]]\naxis = \"z\"\ncenter = 4.5\nwidths = [3.0, 3.0, 3.0]\nfine_side = \"above\"\nfine_mass = 100.0\nsplit = 2\n"
        ),
        "{}",
        c.resolved
    );
}

#[test]
fn multiscale_defaults_and_overrides() {
    use mesomix_engine::spec::SmoothingParams;
    // No [smoothing], no [[interface]]: fixed h, a single resolution.
    let c = load_and_reload(MINIMAL, &[]);
    assert_eq!(c.sim.smoothing, SmoothingParams::default());
    assert_eq!((c.sim.smoothing.variable, c.sim.smoothing.h0), (false, 1.2));
    assert!(c.sim.interfaces.is_empty());
    assert!(
        c.resolved
            .contains("\n[smoothing]\nvariable = false\nh0 = 1.2\n")
    );
    assert!(!c.resolved.contains("[[interface]]"));

    let c = load_and_reload(
        MINIMAL,
        &[
            "run.motion=moving",
            "smoothing.variable=true",
            "smoothing.h0=1.3",
        ],
    );
    assert_eq!(
        c.sim.smoothing,
        SmoothingParams {
            variable: true,
            h0: 1.3,
            grad_h: true,
            fixed_point_iterations: 0,
        }
    );
    // The grad-h force is on with a variable h unless switched off, and ignored with a fixed h
    // (like h0), so the resolved file of a fixed-h run reloads.
    let off = load_and_reload(
        MINIMAL,
        &[
            "run.motion=moving",
            "smoothing.variable=true",
            "smoothing.grad_h=false",
        ],
    );
    assert!(off.sim.smoothing.variable && !off.sim.smoothing.grad_h);
    let fixed = load_and_reload(MINIMAL, &["smoothing.grad_h=true"]);
    assert!(!fixed.sim.smoothing.variable && !fixed.sim.smoothing.grad_h);
    // Split factor 3: the coarse lattice must then hold 3 × 100.
    let c = load_and_reload(
        SEC5_MULTISCALE,
        &[
            "interface.0.split=3",
            "interface.1.split=3",
            "lattice.1.mass=300",
        ],
    );
    assert_eq!(
        c.sim.interfaces.iter().map(|f| f.split).collect::<Vec<_>>(),
        [3, 3]
    );
    assert_eq!(c.sim.interfaces[0].coarse_mass(), 300.0);
    let c = load_and_reload(
        SEC5_MULTISCALE,
        &[
            "interface.0.widths.1=2",
            "interface.1.fine_side=above",
            "interface.0.center=55",
        ],
    );
    assert_eq!(c.sim.interfaces[0].widths, [3.0, 2.0, 3.0]);
    assert_eq!(c.sim.interfaces[0].center, 55.0);
    // An override can append a whole interface.
    let c = load_and_reload(
        &MINIMAL.replace("mass = 25", "mass = 50"),
        &[
            "run.motion=moving",
            "interface.0={axis = \"x\", center = 12.5, fine_side = \"above\", fine_mass = 25}",
        ],
    );
    assert_eq!(c.sim.interfaces.len(), 1);
    assert_eq!(
        (c.sim.interfaces[0].axis, c.sim.interfaces[0].fine_below),
        (0, false)
    );
    // Split 3 without the matching mass names the lattice and both allowed masses.
    let p = problems(SEC5_MULTISCALE, &["interface.0.split=3"]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].starts_with("lattice.1.mass: lattice.1.mass = 200 is neither the fine mass interface.0.fine_mass = 100 nor the coarse mass split × fine_mass = 3 × 100 = 300 of interface.0"),
        "{p:?}"
    );
}

#[test]
fn multiscale_problems_are_all_reported_at_once() {
    let p = problems(
        SEC5_MULTISCALE,
        &[
            "run.motion=fixed",
            "lattice.0.velocity=zero",
            "lattice.1.velocity=zero",
            "smoothing.h0=-1",
            "interface.0.widths=[3, 3, 0]",
            "interface.1.center=-1",
            "interface.1.fine_mass=50",
        ],
    );
    let keys: Vec<&str> = p.iter().map(|m| m.split(':').next().unwrap()).collect();
    let mut sorted = keys.clone();
    sorted.sort();
    assert_eq!(
        sorted,
        [
            "interface",
            "interface.0.widths.2",
            "interface.1.center",
            // lattice.0 (m = 100) is coarse for interface.1 (2 × 50).
            "lattice.1.mass",
            "smoothing.h0",
            "smoothing.variable",
        ],
        "{p:#?}"
    );
    // Walls are exempt from the mass rule.
    let walls = "version = 1
[box]
lengths = [25, 25, 50]
periodic = [true, true, false]
[[lattice]]
kind = \"wall\"
lo = [0, 0, 0]
hi = [25, 25, 15]
cells = [5, 5, 3]
mass = 125
phi = 0.5
[[lattice]]
lo = [0, 0, 15]
hi = [25, 25, 50]
cells = [5, 5, 7]
mass = 100
phi = 0.5
[[interface]]
axis = \"z\"
center = 30
fine_side = \"above\"
fine_mass = 50
[run]
motion = \"moving\"
dt = 0.01
steps = 10
";
    let c = load_and_reload(walls, &[]);
    assert_eq!(c.sim.interfaces[0].coarse_mass(), 100.0);
    // Zones that touch are fine; zones on different axes never clash.
    // interface.0 (fine below) spans [c − 4.5, c + 4.5]; interface.1 spans [0, 9].
    load_and_reload(SEC5_MULTISCALE, &["interface.0.center=95.5"]);
    load_and_reload(SEC5_MULTISCALE, &["interface.0.center=13.5"]);
    let p = problems(SEC5_MULTISCALE, &["interface.0.center=95.6"]);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].contains("through the periodic boundary along z"),
        "{p:?}"
    );
    load_and_reload(
        SEC5_MULTISCALE,
        &["interface.1.axis=x", "interface.1.center=25"],
    );
}
