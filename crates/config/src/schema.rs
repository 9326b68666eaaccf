//! The one definition of every configuration key: used by validation, by override checking and
//! by the generated reference (`docs/config.md`).

use crate::tree::fmt_float;
use mesomix_engine::kernel::KernelKind;
use mesomix_engine::spec::{
    Arrangement, Entropy, EosKind, InitialVelocity, Mobility, Motion, SoluteIntegrator,
    SplitPlacement, WallGuard,
};
use strum::VariantNames;

/// The type of a key's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Ty {
    /// A TOML integer.
    Int,
    /// A TOML float (integers are accepted too).
    Float,
    /// A TOML boolean.
    Bool,
    /// A string from a fixed list.
    Enum(&'static [&'static str]),
    /// An array of exactly three floats (integers accepted).
    Floats3,
    /// An array of exactly three integers.
    Ints3,
    /// An array of exactly three booleans.
    Bools3,
    /// An inline table of dotted keys naming values to change, each checked against its own
    /// key (`[[event]] set`).
    Sets,
}

impl Ty {
    /// The name used in messages and in the reference.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Int => "integer",
            Self::Float => "float",
            Self::Bool => "boolean",
            Self::Enum(_) => "string",
            Self::Floats3 => "array of 3 floats",
            Self::Ints3 => "array of 3 integers",
            Self::Bools3 => "array of 3 booleans",
            Self::Sets => "inline table",
        }
    }

    /// With the indefinite article.
    pub(crate) fn a_name(self) -> String {
        match self {
            Self::Int => "an integer".to_owned(),
            Self::Enum(_) => "a string".to_owned(),
            Self::Float => "a float".to_owned(),
            Self::Bool => "a boolean".to_owned(),
            Self::Sets => "an inline table of dotted keys".to_owned(),
            t => format!("an {}", t.name()),
        }
    }

    /// True for the three-element array types.
    pub(crate) fn is_vec3(self) -> bool {
        matches!(self, Self::Floats3 | Self::Ints3 | Self::Bools3)
    }
}

/// The default of a key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Default {
    /// The key must be given.
    Required,
    /// Integer default.
    Int(i64),
    /// Float default.
    Float(f64),
    /// Enumerated string default.
    Str(&'static str),
    /// Boolean default.
    Bool(bool),
    /// Three booleans.
    Bools3([bool; 3]),
    /// Three floats.
    Floats3([f64; 3]),
    /// Computed from other keys; the text says how.
    Derived(&'static str),
    /// Optional, no value when absent; the text says what absence means.
    Optional(&'static str),
}

/// One end of an allowed range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Limit {
    pub(crate) value: f64,
    pub(crate) inclusive: bool,
}

/// An allowed range of numbers (per element for arrays).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Range {
    pub(crate) min: Option<Limit>,
    pub(crate) max: Option<Limit>,
}

impl Range {
    const ANY: Self = Self {
        min: None,
        max: None,
    };

    const fn gt(v: f64) -> Self {
        Self {
            min: Some(Limit {
                value: v,
                inclusive: false,
            }),
            max: None,
        }
    }

    const fn ge(v: f64) -> Self {
        Self {
            min: Some(Limit {
                value: v,
                inclusive: true,
            }),
            max: None,
        }
    }

    /// `(lo, hi]`.
    const fn above_upto(lo: f64, hi: f64) -> Self {
        Self {
            min: Some(Limit {
                value: lo,
                inclusive: false,
            }),
            max: Some(Limit {
                value: hi,
                inclusive: true,
            }),
        }
    }

    const fn within(lo: f64, hi: f64) -> Self {
        Self {
            min: Some(Limit {
                value: lo,
                inclusive: true,
            }),
            max: Some(Limit {
                value: hi,
                inclusive: true,
            }),
        }
    }

    /// Whether `x` is allowed.
    pub(crate) fn contains(&self, x: f64) -> bool {
        let above = self.min.is_none_or(|l| {
            if l.inclusive {
                x >= l.value
            } else {
                x > l.value
            }
        });
        let below = self.max.is_none_or(|l| {
            if l.inclusive {
                x <= l.value
            } else {
                x < l.value
            }
        });
        above && below
    }

    /// Human-readable form, e.g. `> 0`, `>= 1`, `in [0, 1]`, `1`; `None` for any value.
    pub(crate) fn describe(&self) -> Option<String> {
        let f = |v: f64| fmt_number(v);
        match (self.min, self.max) {
            (None, None) => None,
            (Some(l), None) => Some(format!(
                "{} {}",
                if l.inclusive { ">=" } else { ">" },
                f(l.value)
            )),
            (None, Some(h)) => Some(format!(
                "{} {}",
                if h.inclusive { "<=" } else { "<" },
                f(h.value)
            )),
            (Some(l), Some(h)) if l.value == h.value && l.inclusive && h.inclusive => {
                Some(f(l.value))
            }
            (Some(l), Some(h)) => Some(format!(
                "in {}{}, {}{}",
                if l.inclusive { "[" } else { "(" },
                f(l.value),
                f(h.value),
                if h.inclusive { "]" } else { ")" }
            )),
        }
    }
}

/// A number as short as possible: `1` for 1.0, `0.25`, `1e-9`.
pub(crate) fn fmt_number(v: f64) -> String {
    if v.is_finite() && v == v.trunc() && v.abs() < 1e15 {
        format!("{v}")
    } else {
        fmt_float(v)
    }
}

/// How a section appears in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SectionKind {
    /// The top level of the file (keys outside any section).
    Root,
    /// A `[name]` table.
    Table {
        /// Whether the section must be present (it must if it has required keys).
        required: bool,
    },
    /// A `[[name]]` array of tables.
    Tables {
        /// Whether at least one entry is required (otherwise there may be none).
        required: bool,
    },
    /// A table inside the `[parent]` table (never required). The section's name is the dotted
    /// `parent.local`; the table is the value of key `local` of `[parent]`.
    Sub {
        /// The enclosing top-level section.
        parent: &'static str,
        /// Whether it is written (in the reference and the resolved text) as an inline table
        /// `local = { … }` inside `[parent]` rather than under its own `[parent.local]` header.
        /// Both forms are read.
        inline: bool,
    },
}

/// A section of the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SectionDesc {
    /// Name (`""` for the top level).
    pub(crate) name: &'static str,
    /// How it appears.
    pub(crate) kind: SectionKind,
    /// One-line description for the reference.
    pub(crate) doc: &'static str,
}

impl SectionDesc {
    /// The name within its parent (`eos` for `fluid.eos`); the name itself for top-level sections.
    pub(crate) fn local(&self) -> &'static str {
        match self.kind {
            SectionKind::Sub { parent, .. } => &self.name[parent.len() + 1..],
            _ => self.name,
        }
    }

    /// How the section is written, for messages: `[run]`, `[[lattice]]`, `[fluid.eos]`, or
    /// `integrator = { … }` in [run]`.
    pub(crate) fn header(&self) -> String {
        match self.kind {
            SectionKind::Root => "the top of the file".to_owned(),
            SectionKind::Table { .. } => format!("[{}]", self.name),
            SectionKind::Tables { .. } => format!("[[{}]]", self.name),
            SectionKind::Sub { inline: false, .. } => format!("[{}]", self.name),
            SectionKind::Sub {
                parent,
                inline: true,
            } => format!("`{} = {{ … }}` in [{parent}]", self.local()),
        }
    }

    /// An inline-table example of the section's keys, e.g. `{ kind = "groot_warren", lambda = 0.5 }`.
    pub(crate) fn inline_example(&self) -> String {
        let keys: Vec<String> = keys_of(self.name)
            .map(|k| format!("{} = {}", k.key, k.example))
            .collect();
        format!("{{ {} }}", keys.join(", "))
    }
}

/// One configuration key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct KeyDesc {
    /// Section name (`""` for top-level keys).
    pub(crate) section: &'static str,
    /// Key name within the section.
    pub(crate) key: &'static str,
    /// Value type.
    pub(crate) ty: Ty,
    /// Default, or required.
    pub(crate) default: Default,
    /// Allowed numbers (per element for arrays).
    pub(crate) range: Range,
    /// Example value as TOML text (used in help texts).
    pub(crate) example: &'static str,
    /// One-line description.
    pub(crate) doc: &'static str,
    /// Advice shown when the value is out of range.
    pub(crate) hint: &'static str,
}

impl KeyDesc {
    /// `section.key` (just `key` at the top level; lattice keys as `lattice.N.key`).
    pub(crate) fn dotted(&self) -> String {
        match section(self.section).map(|s| s.kind) {
            Some(SectionKind::Root) | None => self.key.to_owned(),
            Some(SectionKind::Tables { .. }) => format!("{}.N.{}", self.section, self.key),
            Some(SectionKind::Table { .. } | SectionKind::Sub { .. }) => {
                format!("{}.{}", self.section, self.key)
            }
        }
    }
}

/// Every section, in the order of the reference and of the resolved configuration.
pub(crate) const SECTIONS: &[SectionDesc] = &[
    SectionDesc {
        name: "",
        kind: SectionKind::Root,
        doc: "Top-level keys.",
    },
    SectionDesc {
        name: "box",
        kind: SectionKind::Table { required: true },
        doc: "The orthorhombic simulation box `[0, Lx) × [0, Ly) × [0, Lz)`.",
    },
    SectionDesc {
        name: "fluid",
        kind: SectionKind::Table { required: false },
        doc: "Thermodynamic state and transport coefficients (reduced units, k_B = 1).",
    },
    SectionDesc {
        name: "fluid.eos",
        kind: SectionKind::Sub {
            parent: "fluid",
            inline: false,
        },
        doc: "The equation of state p(ρ) (MODEL.md §3), a sub-table of `[fluid]` (write it under a \
              `[fluid.eos]` header, or as `eos = { … }` in `[fluid]`). Every form has dp/dρ = c² \
              at ρ = ρ_0. Only moving particles feel the pressure.",
    },
    SectionDesc {
        name: "concentration",
        kind: SectionKind::Table { required: false },
        doc: "The solute mass-fraction model (MODEL.md §4).",
    },
    SectionDesc {
        name: "kernel",
        kind: SectionKind::Table { required: false },
        doc: "The smoothing kernel (MODEL.md §1); every kernel has support radius 2h.",
    },
    SectionDesc {
        name: "smoothing",
        kind: SectionKind::Table { required: false },
        doc: "The smoothing-length policy of fluid particles (MODEL.md §2). By default every \
              particle keeps the `smoothing_length` of its lattice; with `variable = true` (moving \
              particles only) h_i = h_0 ν_i^(−1/3) is updated from each density pass, as in the \
              paper's multiscale runs (walls keep their lattice h).",
    },
    SectionDesc {
        name: "lattice",
        kind: SectionKind::Tables { required: true },
        doc: "Particle lattices, one `[[lattice]]` each (at least one): a cell-centred simple-cubic \
              lattice of particles filling `[lo, hi)`. Tags are assigned in file order. A lattice \
              with `kind = \"wall\"` is a wall of frozen particles (MODEL.md §6): it takes part \
              in the density sums, its `phi` is a Dirichlet value (never integrated) and the \
              boundary conditions hold on its plane `wall_plane`, normal to `wall_axis`.",
    },
    SectionDesc {
        name: "walls",
        kind: SectionKind::Table { required: false },
        doc: "The Morris wall treatment (MODEL.md §6), used when some lattice is a wall: for a \
              fluid–wall pair β = min(β_max, 1 + d_w/d_f), with one β_max for the velocity and one \
              for the φ condition.",
    },
    SectionDesc {
        name: "interface",
        kind: SectionKind::Tables { required: false },
        doc: "Planar resolution interfaces (MODEL.md §8), one `[[interface]]` each (any number; \
              moving particles only): along `axis` the zones fine bulk | refining | overlap | \
              coarsening | coarse bulk, the overlap centred on `center`. Coarse particles (mass \
              `split` × `fine_mass`) split into `split` fine ones in the refining zone and beyond \
              on the fine side; fine particles merge in the coarsening zone and beyond. Every \
              fluid lattice holds fine or coarse particles of every interface. The paper's runs \
              also set `smoothing.variable = true` (not required).",
    },
    SectionDesc {
        name: "run",
        kind: SectionKind::Table { required: true },
        doc: "Time stepping and sampling.",
    },
    SectionDesc {
        name: "run.integrator",
        kind: SectionKind::Sub {
            parent: "run",
            inline: true,
        },
        doc: "The integrator for moving particles (MODEL.md §7), an inline table in `[run]`: \
              `integrator = { kind = \"groot_warren\", lambda = 0.5 }` (a `[run.integrator]` \
              header works too). Fixed particles always use Euler–Maruyama.",
    },
    SectionDesc {
        name: "neighbour",
        kind: SectionKind::Table { required: false },
        doc: "The Verlet neighbour list of moving particles: pairs within the largest kernel support \
              plus `skin` are listed, and the list is rebuilt when some particle has moved more \
              than skin/2 since the last build.",
    },
    SectionDesc {
        name: "event",
        kind: SectionKind::Tables { required: false },
        doc: "Changes of values during the run, one `[[event]]` each (any number, applied in file \
              order): at a time (`at_time`) or a step (`at_step`, counted from the start of the \
              run, equilibration included), the values in `set` take effect before that step. \
              Settable: `lattice.N.phi` and `lattice.N.wall_velocity` of a wall lattice N (0-based, \
              as in `--set`), and `fluid.body_force`.",
    },
    SectionDesc {
        name: "output",
        kind: SectionKind::Table { required: false },
        doc: "What the run writes.",
    },
    SectionDesc {
        name: "profile",
        kind: SectionKind::Tables { required: false },
        doc: "Binned, time-averaged profiles along an axis, one `[[profile]]` each (any number): \
              particle count, density, φ (with its standard error), velocity and smoothing length \
              per bin, averaged over consecutive windows of production time and written as \
              `profiles/<axis>_<k>.csv`.",
    },
];

/// The `[concentration] scheme` values.
pub(crate) const SCHEMES: &[&str] = &["generic", "paper", SCHEME_OFF];
/// `concentration.scheme = "off"`: no solute (not a `Scheme`).
pub(crate) const SCHEME_OFF: &str = "off";
/// The `[concentration] entropy` values.
pub(crate) const ENTROPIES: &[&str] = Entropy::VARIANTS;
/// The `[concentration] mobility` values.
pub(crate) const MOBILITIES: &[&str] = Mobility::VARIANTS;
/// The `[concentration] bounds` values.
pub(crate) const BOUNDS: &[&str] = &["substep", "stop"];
/// The `[kernel] kind` values (the engine's `KernelKind::name`s).
pub(crate) const KERNELS: &[&str] = KernelKind::VARIANTS;
/// The `[run] motion` values.
pub(crate) const MOTIONS: &[&str] = Motion::VARIANTS;
/// Values of `run.solute_integrator`.
pub(crate) const SOLUTE_INTEGRATORS: &[&str] = SoluteIntegrator::VARIANTS;
/// The `[fluid.eos] kind` values.
pub(crate) const EOS_KINDS: &[&str] = EosKind::VARIANTS;
/// The `[[lattice]] velocity` values.
pub(crate) const VELOCITIES: &[&str] = InitialVelocity::VARIANTS;
/// The `[[lattice]] arrangement` values.
pub(crate) const ARRANGEMENTS: &[&str] = Arrangement::VARIANTS;
/// The `run.integrator.kind` values.
pub(crate) const INTEGRATORS: &[&str] = &["groot_warren"];
/// The `[[lattice]] kind` values.
pub(crate) const LATTICE_KINDS: &[&str] = &["fluid", "wall"];
/// The `[[interface]] fine_side` values.
pub(crate) const FINE_SIDES: &[&str] = &["below", "above"];
/// The `[[interface]] split_placement` values.
pub(crate) const SPLIT_PLACEMENTS: &[&str] = SplitPlacement::VARIANTS;
/// Axis names (`[[lattice]] wall_axis`, `[[profile]] axis`), in index order.
pub(crate) const AXIS_NAMES: &[&str] = &["x", "y", "z"];
/// The `[walls] guard` values.
pub(crate) const GUARDS: &[&str] = WallGuard::VARIANTS;

/// `output.trajectory_phase`.
pub(crate) const TRAJECTORY_PHASES: &[&str] = crate::plan::TrajectoryPhase::VARIANTS;

/// What an `[[event]] set` may change, for messages and the reference.
pub(crate) const SETTABLE: &str =
    "`lattice.N.phi`, `lattice.N.wall_velocity` (N a wall lattice) and `fluid.body_force`";

/// The Tait exponent γ when `fluid.eos.kind = "tait"` and `exponent` is not given.
pub(crate) const DEFAULT_TAIT_EXPONENT: f64 = 7.0;

/// The Verlet skin without `neighbour.skin` is the largest kernel support 2h divided by this
/// (a division, so that 2h = 12 gives exactly 1.2).
pub(crate) const SUPPORT_OVER_DEFAULT_SKIN: f64 = 10.0;

/// The smoothing length of a lattice without `smoothing_length`, in units of its largest spacing.
pub(crate) const DEFAULT_H_OVER_SPACING: f64 = 1.2;

/// Tolerance of the geometric cross-checks (lattice inside box, overlaps, support vs box).
pub(crate) const GEOMETRY_TOLERANCE: f64 = 1e-9;

/// The largest total number of particles accepted.
pub(crate) const MAX_PARTICLES: u64 = 1_000_000_000;

/// Every key, grouped by section in [`SECTIONS`] order.
pub(crate) const KEYS: &[KeyDesc] = &[
    KeyDesc {
        section: "",
        key: "version",
        ty: Ty::Int,
        default: Default::Required,
        range: Range::within(1.0, 1.0),
        example: "1",
        doc: "Configuration format version.",
        hint: "this build of mesomix reads configuration version 1",
    },
    // [box]
    KeyDesc {
        section: "box",
        key: "lengths",
        ty: Ty::Floats3,
        default: Default::Required,
        range: Range::gt(0.0),
        example: "[25.0, 25.0, 25.0]",
        doc: "Edge lengths Lx, Ly, Lz.",
        hint: "every edge of the box needs a positive length",
    },
    KeyDesc {
        section: "box",
        key: "periodic",
        ty: Ty::Bools3,
        default: Default::Bools3([true, true, true]),
        range: Range::ANY,
        example: "[true, true, false]",
        doc: "Periodicity along x, y, z.",
        hint: "",
    },
    // [fluid]
    KeyDesc {
        section: "fluid",
        key: "temperature",
        ty: Ty::Float,
        default: Default::Float(1.0),
        range: Range::ge(0.0),
        example: "1.0",
        doc: "Temperature T (k_B = 1). 0 switches the velocity noise off: deterministic SDPD, \
              the large-mass limit (moving runs).",
        hint: "the paper's cases all use T = 1",
    },
    KeyDesc {
        section: "fluid",
        key: "molecule_mass",
        ty: Ty::Float,
        default: Default::Float(1.0),
        range: Range::gt(0.0),
        example: "1.0",
        doc: "Molecular mass m_0; a particle of mass m holds N = m/m_0 molecules.",
        hint: "reduced units take m_0 = 1",
    },
    KeyDesc {
        section: "fluid",
        key: "diffusivity",
        ty: Ty::Float,
        default: Default::Float(1.0),
        range: Range::ge(0.0),
        example: "1.0",
        doc: "Diffusion coefficient D (units M L⁻¹ t⁻¹; the Fickian diffusivity is D/ρ).",
        hint: "D = 0 switches diffusion off; the paper uses D = 1",
    },
    KeyDesc {
        section: "fluid",
        key: "shear_viscosity",
        ty: Ty::Float,
        default: Default::Float(0.0),
        range: Range::ge(0.0),
        example: "1.967",
        doc: "Shear viscosity η (moving particles only).",
        hint: "a viscosity cannot be negative; the paper's Sec. IV case 2 uses η = 1.967",
    },
    KeyDesc {
        section: "fluid",
        key: "bulk_viscosity",
        ty: Ty::Float,
        default: Default::Float(0.0),
        range: Range::ge(0.0),
        example: "0.966",
        doc: "Bulk viscosity ζ (moving particles only); with `run.motion = \"moving\"` the pair \
              noise needs 5η/3 − ζ ≥ 0.",
        hint: "a viscosity cannot be negative; the paper's Sec. IV case 2 uses ζ = 0.966",
    },
    KeyDesc {
        section: "fluid",
        key: "body_force",
        ty: Ty::Floats3,
        default: Default::Floats3([0.0, 0.0, 0.0]),
        range: Range::ANY,
        example: "[0.0, 0.0, 0.001]",
        doc: "Body force per unit mass g (an acceleration) on every fluid particle, e.g. to drive \
              a Poiseuille flow; nonzero needs `run.motion = \"moving\"`. An `[[event]]` can \
              change it.",
        hint: "",
    },
    // [fluid.eos]
    KeyDesc {
        section: "fluid.eos",
        key: "kind",
        ty: Ty::Enum(EOS_KINDS),
        default: Default::Str("linear"),
        range: Range::ANY,
        example: "\"linear\"",
        doc: "`linear`: p = c²(ρ − ρ_0) + p_b; `tait`: p = (ρ_0 c²/γ)[(ρ/ρ_0)^γ − 1] + p_b.",
        hint: "",
    },
    KeyDesc {
        section: "fluid.eos",
        key: "sound_speed",
        ty: Ty::Float,
        default: Default::Float(5.0),
        range: Range::gt(0.0),
        example: "5.0",
        doc: "Sound speed c at ρ_0.",
        hint: "the paper uses c = 5 (quasi-incompressible)",
    },
    KeyDesc {
        section: "fluid.eos",
        key: "density",
        ty: Ty::Float,
        default: Default::Float(0.8),
        range: Range::gt(0.0),
        example: "0.8",
        doc: "Reference density ρ_0.",
        hint: "the paper's fluid has ρ = 0.8",
    },
    KeyDesc {
        section: "fluid.eos",
        key: "background_pressure",
        ty: Ty::Float,
        default: Default::Derived("c²ρ_0 for `linear` (Morris's p = c²ρ), 0 for `tait`"),
        range: Range::ANY,
        example: "20.0",
        doc: "Background pressure p_b.",
        hint: "",
    },
    KeyDesc {
        section: "fluid.eos",
        key: "exponent",
        ty: Ty::Float,
        default: Default::Derived("`7.0` for `tait`; not used by `linear` (giving it is an error)"),
        range: Range::ge(1.0),
        example: "7.0",
        doc: "Tait exponent γ (only with `kind = \"tait\"`).",
        hint: "LAMMPS and Mirheo use γ = 7",
    },
    // [concentration]
    KeyDesc {
        section: "concentration",
        key: "scheme",
        ty: Ty::Enum(SCHEMES),
        default: Default::Str("generic"),
        range: Range::ANY,
        example: "\"generic\"",
        doc: "Drift scheme: `generic` (exact GENERIC drift, stationary law ∝ exp(S)), `paper` \
              (the paper's Eq. (21) with g = 0), `off` (no solute).",
        hint: "",
    },
    KeyDesc {
        section: "concentration",
        key: "entropy",
        ty: Ty::Enum(ENTROPIES),
        default: Default::Str("binomial"),
        range: Range::ANY,
        example: "\"binomial\"",
        doc: "Mixing entropy: `binomial` (exact counting) or `stirling` (the paper's Eq. (6)).",
        hint: "",
    },
    KeyDesc {
        section: "concentration",
        key: "mobility",
        ty: Ty::Enum(MOBILITIES),
        default: Default::Str("harmonic"),
        range: Range::ANY,
        example: "\"harmonic\"",
        doc: "Pair mobility Ψ: `harmonic` (paper) or `arithmetic`.",
        hint: "",
    },
    KeyDesc {
        section: "concentration",
        key: "bounds",
        ty: Ty::Enum(BOUNDS),
        default: Default::Str("substep"),
        range: Range::ANY,
        example: "\"substep\"",
        doc: "When a step would take φ outside [0, 1]: `substep` (redo it with Brownian-bridge \
              sub-steps) or `stop`.",
        hint: "",
    },
    KeyDesc {
        section: "concentration",
        key: "max_substep_depth",
        ty: Ty::Int,
        default: Default::Int(30),
        range: Range::within(1.0, 50.0),
        example: "30",
        doc: "Most halvings of a step under `bounds = \"substep\"`. Only the failing part of a \
              step is refined, so a deep refinement costs about 2 sweeps per level. Near φ = 0 \
              with a few solute molecules per particle (m = 25, φ̄ = 0.1) depths above 20 occur.",
        hint: "30 is the default; a run that needs more than 50 halvings should use a smaller run.dt",
    },
    KeyDesc {
        section: "concentration",
        key: "antithetic",
        ty: Ty::Bool,
        default: Default::Bool(false),
        range: Range::ANY,
        example: "true",
        doc: "If true, every solute noise increment has its sign flipped (ξ_ij → −ξ_ij, MODEL \
              §4.2): the run is the *antithetic partner* of the same run with `false`. The \
              momentum noise is untouched, so where nothing that moves the particles reads φ \
              (one EOS, events that do not read φ) both runs have the same positions, and the \
              average of a φ statistic over the pair cancels the noise to first order \
              (variance reduction; docs/validation.md, Sec. V's `paper` offset). Each run on \
              its own samples the same law.",
        hint: "false is the default; use true only for the second run of an antithetic pair",
    },
    // [kernel]
    KeyDesc {
        section: "kernel",
        key: "kind",
        ty: Ty::Enum(KERNELS),
        default: Default::Str("cubic_spline"),
        range: Range::ANY,
        example: "\"cubic_spline\"",
        doc: "`cubic_spline` (M4, the paper's Eq. (4)), `lucy` or `wendland_c2`.",
        hint: "",
    },
    // [smoothing]
    KeyDesc {
        section: "smoothing",
        key: "variable",
        ty: Ty::Bool,
        default: Default::Bool(false),
        range: Range::ANY,
        example: "true",
        doc: "If true, h_i = h_0 ν_i^(−1/3) for every fluid particle, from the number density ν_i \
              of each density pass (used from the next step on; the lattice `smoothing_length` \
              is the start value); needs `run.motion = \"moving\"`. False: h stays the lattice's.",
        hint: "",
    },
    KeyDesc {
        section: "smoothing",
        key: "h0",
        ty: Ty::Float,
        default: Default::Float(1.2),
        range: Range::gt(0.0),
        example: "1.2",
        doc: "h_0 of h_i = h_0 ν_i^(−1/3) (only with `variable = true`); 1.2 gives h = 1.2 × the \
              lattice spacing in the bulk (6.0 at m = 100, 7.5 at m = 200).",
        hint: "MODEL.md §2 uses h_0 = 1.2",
    },
    KeyDesc {
        section: "smoothing",
        key: "grad_h",
        ty: Ty::Bool,
        default: Default::Bool(true),
        range: Range::ANY,
        example: "false",
        doc: "With `variable = true`: add the grad-h pressure force, so that the conservative \
              dynamics keep E = Σ ½mv² + Σ m e(ρ) although h follows the particles (beyond \
              MODEL §5, whose force is −∇E only at fixed h; without it the coarsening zones of \
              a split factor 3 run 2–3 % warm). Costs a gather and a pair loop per step (the \
              Sec. V box: 1.45× the step time); `false` gives MODEL §5's force alone. Ignored \
              with a fixed h. docs/validation.md (\"What heats the n = 3 coarsening zones\") has \
              the derivation and the measurements.",
        hint: "",
    },
    KeyDesc {
        section: "smoothing",
        key: "fixed_point_iterations",
        ty: Ty::Int,
        default: Default::Int(0),
        range: Range::within(0.0, 20.0),
        example: "2",
        doc: "With `variable = true`: how many extra times per step h_i = h_0 ν_i^(−1/3) is set \
              from the density sums and the sums redone at the new h, towards the fixed point \
              of MODEL §2 (0: h follows the previous step's ν, lagging one step). The grad-h \
              force is exact at the fixed point; each round costs one more density pass. A \
              round that would carry a support beyond the neighbour list's skin is skipped. \
              One round removes 96 % of the conservative-energy drift the lag causes, at +15 % \
              per step, and changes no validation's result (docs/validation.md, \"h at its \
              fixed point\").",
        hint: "a count of rounds from 0 to 20",
    },
    // [[lattice]]
    KeyDesc {
        section: "lattice",
        key: "kind",
        ty: Ty::Enum(LATTICE_KINDS),
        default: Default::Str("fluid"),
        range: Range::ANY,
        example: "\"wall\"",
        doc: "`fluid`, or `wall`: frozen particles on the continuation of the fluid lattice, at \
              least one kernel support 2h thick along `wall_axis` (the largest 2h of all \
              lattices); walls need at least one fluid lattice, and no fluid lattice may reach \
              past a wall plane into the wall's side.",
        hint: "",
    },
    KeyDesc {
        section: "lattice",
        key: "lo",
        ty: Ty::Floats3,
        default: Default::Required,
        range: Range::ANY,
        example: "[0.0, 0.0, 0.0]",
        doc: "Lower corner of the lattice region (inside the box).",
        hint: "",
    },
    KeyDesc {
        section: "lattice",
        key: "hi",
        ty: Ty::Floats3,
        default: Default::Required,
        range: Range::ANY,
        example: "[25.0, 25.0, 25.0]",
        doc: "Upper corner (exclusive), above `lo` on every axis and inside the box.",
        hint: "",
    },
    KeyDesc {
        section: "lattice",
        key: "cells",
        ty: Ty::Ints3,
        default: Default::Required,
        range: Range::ge(1.0),
        example: "[8, 8, 8]",
        doc: "Number of cells (particles) along each axis.",
        hint: "every axis needs at least one particle",
    },
    KeyDesc {
        section: "lattice",
        key: "arrangement",
        ty: Ty::Enum(ARRANGEMENTS),
        default: Default::Str("simple_cubic"),
        range: Range::ANY,
        example: "\"bcc\"",
        doc: "The particles' places in each of the `cells`: `simple_cubic` (one at the centre) or \
              `bcc` (two, at a/4 and 3a/4 along each axis: body-centred cubic, 2 × cells \
              particles). With a large background pressure a simple-cubic start melts slowly and \
              heats the fluid for ~100 time units; a bcc start at the same number density is \
              stable (docs/equilibration.md). Fluid lattices only.",
        hint: "",
    },
    KeyDesc {
        section: "lattice",
        key: "mass",
        ty: Ty::Float,
        default: Default::Required,
        range: Range::gt(0.0),
        example: "25.0",
        doc: "Mass of each particle.",
        hint: "the paper uses 25, 100 and 200",
    },
    KeyDesc {
        section: "lattice",
        key: "phi",
        ty: Ty::Float,
        default: Default::Required,
        range: Range::within(0.0, 1.0),
        example: "0.25",
        doc: "Initial solute mass fraction φ of each particle; for a wall, its Dirichlet value \
              (an `[[event]]` can change it).",
        hint: "φ is a mass fraction",
    },
    KeyDesc {
        section: "lattice",
        key: "alternate_mass",
        ty: Ty::Float,
        default: Default::Optional("not set: every particle has `mass`"),
        range: Range::gt(0.0),
        example: "200.0",
        doc: "If set, particles with odd ix+iy+iz get this mass instead (a checkerboard of two masses).",
        hint: "leave it out for a lattice of equal masses",
    },
    KeyDesc {
        section: "lattice",
        key: "smoothing_length",
        ty: Ty::Float,
        default: Default::Derived("1.2 × lattice spacing (largest over the axes)"),
        range: Range::gt(0.0),
        example: "3.75",
        doc: "Smoothing length h of each particle; the kernel support is 2h, which must reach \
              the lattice's nearest particle.",
        hint: "leave it out to get 1.2 × the lattice spacing (56 neighbours)",
    },
    KeyDesc {
        section: "lattice",
        key: "velocity",
        ty: Ty::Enum(VELOCITIES),
        default: Default::Str("zero"),
        range: Range::ANY,
        example: "\"thermal\"",
        doc: "Initial velocities: `zero`, or `thermal` (Maxwell at `fluid.temperature`, then the \
              total momentum of all fluid particles is removed; needs `run.motion = \"moving\"`; \
              not for walls, whose particles are frozen).",
        hint: "",
    },
    KeyDesc {
        section: "lattice",
        key: "wall_axis",
        ty: Ty::Enum(AXIS_NAMES),
        default: Default::Derived(
            "the only non-periodic box axis if exactly one is non-periodic; otherwise required \
             (walls only)",
        ),
        range: Range::ANY,
        example: "\"z\"",
        doc: "Axis normal to the wall plane (only for `kind = \"wall\"`); must be non-periodic.",
        hint: "",
    },
    KeyDesc {
        section: "lattice",
        key: "wall_plane",
        ty: Ty::Float,
        default: Default::Derived(
            "the lattice face away from the box boundary: `hi` along `wall_axis` if `lo` is 0 \
             there, `lo` if `hi` is the box length; otherwise required (walls only)",
        ),
        range: Range::ANY,
        example: "20.0",
        doc: "Position of the wall plane along `wall_axis` (only for `kind = \"wall\"`), in \
              [0, box length]; the wall lattice lies on one side of it (at or below: the fluid is \
              above; at or above: the fluid is below), never across it.",
        hint: "",
    },
    KeyDesc {
        section: "lattice",
        key: "wall_velocity",
        ty: Ty::Floats3,
        default: Default::Derived("`[0.0, 0.0, 0.0]` for walls (walls only)"),
        range: Range::ANY,
        example: "[1.0, 0.0, 0.0]",
        doc: "Velocity of the wall (no-slip value, e.g. Couette flow; only for \
              `kind = \"wall\"`), along the plane: its component along `wall_axis` must be 0. \
              Nonzero needs `run.motion = \"moving\"`. An `[[event]]` can change it.",
        hint: "",
    },
    // [walls]
    KeyDesc {
        section: "walls",
        key: "beta_max_velocity",
        ty: Ty::Float,
        default: Default::Float(10.0),
        range: Range::ge(1.0),
        example: "10.0",
        doc: "β_max of the velocity condition. Morris uses 1.5 for stability; measured here \
              (docs/validation.md, walls) it lets the fluid slip at the wall (Poiseuille, m = 100, \
              L = 40: +4 % of u_max next to the wall at 3, 2 % at 10; Couette on the lattice \
              2 % at 1.5, 0.4 % at 3), and 10 is stable at Δt = 0.05.",
        hint: "β = min(β_max, 1 + d_w/d_f) is at least 1; Morris uses 1.5",
    },
    KeyDesc {
        section: "walls",
        key: "beta_max_phi",
        ty: Ty::Float,
        default: Default::Float(3.0),
        range: Range::ge(1.0),
        example: "3.0",
        doc: "β_max of the φ (Dirichlet) condition (MODEL.md §6: 3 is more accurate than 1.5).",
        hint: "β = min(β_max, 1 + d_w/d_f) is at least 1; MODEL.md §6 recommends 3",
    },
    KeyDesc {
        section: "walls",
        key: "repulsion_range",
        ty: Ty::Float,
        default: Default::Derived("0.25 × the smallest wall lattice spacing along its wall axis"),
        range: Range::ge(0.0),
        example: "1.25",
        doc: "Range δ of a soft repulsion U(d) = ε (1 − d/δ)² of every wall plane on fluid \
              particles closer than δ to it (no penetration; conservative, so it leaves the \
              equilibrium statistics alone beyond δ). 0 switches it off.",
        hint: "",
    },
    KeyDesc {
        section: "walls",
        key: "repulsion_energy",
        ty: Ty::Float,
        default: Default::Derived("10 k_BT (`fluid.temperature`)"),
        range: Range::ge(0.0),
        example: "10.0",
        doc: "Height ε of the wall repulsion at the plane (energy units). With the defaults a \
              thermal particle reaches the plane with probability ~e⁻¹⁰; the reflective guard \
              behind it counts every crossing.",
        hint: "",
    },
    KeyDesc {
        section: "walls",
        key: "guard",
        ty: Ty::Enum(GUARDS),
        default: Default::Str("reflect"),
        range: Range::ANY,
        example: "\"reflect\"",
        doc: "When a fluid particle crosses a wall plane: `reflect` (mirror it back and reverse \
              its normal velocity relative to the wall; counted) or `stop` (stop the run).",
        hint: "",
    },
    // [[interface]]
    KeyDesc {
        section: "interface",
        key: "axis",
        ty: Ty::Enum(AXIS_NAMES),
        default: Default::Required,
        range: Range::ANY,
        example: "\"z\"",
        doc: "Axis normal to the interface plane.",
        hint: "",
    },
    KeyDesc {
        section: "interface",
        key: "center",
        ty: Ty::Float,
        default: Default::Required,
        range: Range::ANY,
        example: "100.0",
        doc: "Position of the centre of the overlap zone along `axis`, in [0, box length]; on a \
              non-periodic axis the whole zone must lie inside the box. The zones of two \
              interfaces along the same axis must not overlap (minimum image along a periodic \
              axis); they may touch.",
        hint: "",
    },
    KeyDesc {
        section: "interface",
        key: "widths",
        ty: Ty::Floats3,
        default: Default::Floats3([3.0, 3.0, 3.0]),
        range: Range::gt(0.0),
        example: "[3.0, 3.0, 3.0]",
        doc: "Widths of the refining, overlap and coarsening zones (in this order, from the fine \
              side); the zone spans [center − w_r − w_o/2, center + w_o/2 + w_c] with the fine \
              side below (mirrored above).",
        hint: "every zone needs a positive width; the paper uses 3 each",
    },
    KeyDesc {
        section: "interface",
        key: "fine_side",
        ty: Ty::Enum(FINE_SIDES),
        default: Default::Required,
        range: Range::ANY,
        example: "\"below\"",
        doc: "Which side of `center` is fine: `below` (smaller coordinates) or `above`.",
        hint: "",
    },
    KeyDesc {
        section: "interface",
        key: "fine_mass",
        ty: Ty::Float,
        default: Default::Required,
        range: Range::gt(0.0),
        example: "100.0",
        doc: "Mass m_1 of the fine particles. Every fluid lattice's `mass` (and \
              `alternate_mass`) must equal `fine_mass` or `split` × `fine_mass` exactly; walls \
              are exempt.",
        hint: "a particle mass is positive; the paper uses 100 (fine) and 200 (coarse)",
    },
    KeyDesc {
        section: "interface",
        key: "split",
        ty: Ty::Int,
        default: Default::Int(2),
        range: Range::within(2.0, 64.0),
        example: "2",
        doc: "Split factor n: coarse particles have mass n m_1 and split into n fine ones; n fine \
              particles merge into one coarse one.",
        hint: "a coarse particle splits into 2 to 64 fine ones; the paper uses 2",
    },
    KeyDesc {
        section: "interface",
        key: "split_placement",
        ty: Ty::Enum(SPLIT_PLACEMENTS),
        default: Default::Str("boltzmann"),
        range: Range::ANY,
        example: "\"boltzmann\"",
        doc: "Where a split puts its daughters and a merge the merged particle. `paper`: the \
              paper's Eq. (32), one draw uniform in the ball of radius h, daughters at the \
              parent's velocity, merged particles at the centre of mass (Eq. (33)) — in the \
              paper's Sec. V fluid each split puts ≈ 60–100 k_BT of pressure energy into the \
              fluid and the interface runs hot. `boltzmann`: `split_candidates` draws in the \
              ball of radius h/2 (centre of mass kept), one of them taken with probability \
              ∝ exp(−ΔU/k_BT), ΔU the change of the conservative energy Σ m e(ρ) it would make, \
              and the daughters' relative velocities from the Maxwell distribution; a merged \
              particle at one of `split_candidates` spots (the centre of mass and draws within \
              h/4 of it) chosen the same way, and every new particle's centre-of-mass velocity \
              drawn afresh from the Maxwell distribution about the local flow (particles that \
              cross into a zone are hot), the momentum change going to its neighbours. Momentum \
              is kept exactly either way. New particles get the smoothing length h_0 ν^(−1/3) \
              settles at around them. MODEL §8; docs/validation.md has the measurements.",
        hint: "",
    },
    KeyDesc {
        section: "interface",
        key: "split_candidates",
        ty: Ty::Int,
        default: Default::Int(32),
        range: Range::within(1.0, 1024.0),
        example: "32",
        doc: "Number of candidate displacement sets per split, and of spots per merge, for \
              `split_placement = \"boltzmann\"` (each costs one evaluation of the densities \
              around the event).",
        hint: "between 1 and 1024 candidates; 32 is plenty",
    },
    // [run]
    KeyDesc {
        section: "run",
        key: "motion",
        ty: Ty::Enum(MOTIONS),
        default: Default::Str("fixed"),
        range: Range::ANY,
        example: "\"fixed\"",
        doc: "`fixed` (particles stay on their lattice) or `moving` (SDPD with flow).",
        hint: "",
    },
    KeyDesc {
        section: "run",
        key: "solute_integrator",
        ty: Ty::Enum(SOLUTE_INTEGRATORS),
        default: Default::Str("split"),
        range: Range::ANY,
        example: "\"split\"",
        doc: "How φ is advanced when particles move: `split` (after each momentum step, \
              Euler–Maruyama at the new positions, with the Brownian-bridge sub-steps of \
              `concentration.bounds`) or `groot_warren` (φ at the velocity points, MODEL §7; \
              a φ outside [0, 1] stops the run). With the default λ = 0.5 `groot_warren` samples \
              the stationary variance of every linear solute mode without time-step bias, where \
              `split` is high by kΔt/2 (k the particle's solute relaxation rate; measured in the \
              paper's Sec. V fluid at Δt = 0.02: +0.17 % at m = 100, +0.13 % at m = 200); \
              docs/validation.md derives and measures both.",
        hint: "",
    },
    KeyDesc {
        section: "run",
        key: "dt",
        ty: Ty::Float,
        default: Default::Required,
        range: Range::gt(0.0),
        example: "0.01",
        doc: "Time step Δt. A Δt above the explicit-SPH rules of thumb for the smallest h \
              (acoustic 0.25 h/c, viscous 0.125 h² ρ₀/η and body force 0.25 √(h/|g|) when \
              particles move; solute diffusion 0.125 h² ρ₀/D) is warned about before the run.",
        hint: "the paper uses 0.001 to 0.01",
    },
    KeyDesc {
        section: "run",
        key: "equilibration_steps",
        ty: Ty::Int,
        default: Default::Int(0),
        range: Range::ge(0.0),
        example: "5000",
        doc: "Steps run before sampling starts.",
        hint: "use 0 for no equilibration",
    },
    KeyDesc {
        section: "run",
        key: "steps",
        ty: Ty::Int,
        default: Default::Required,
        range: Range::ge(1.0),
        example: "100000",
        doc: "Production (sampled) steps.",
        hint: "a run needs at least one production step",
    },
    KeyDesc {
        section: "run",
        key: "sample_every",
        ty: Ty::Int,
        default: Default::Int(10),
        range: Range::ge(1.0),
        example: "10",
        doc: "Sample every this many production steps (at most `steps`).",
        hint: "use 1 to sample every step",
    },
    KeyDesc {
        section: "run",
        key: "seed",
        ty: Ty::Int,
        default: Default::Int(1),
        range: Range::ge(0.0),
        example: "1",
        doc: "Seed of every noise stream (same seed and input ⇒ same trajectory).",
        hint: "seeds are non-negative integers",
    },
    // run.integrator
    KeyDesc {
        section: "run.integrator",
        key: "kind",
        ty: Ty::Enum(INTEGRATORS),
        default: Default::Str("groot_warren"),
        range: Range::ANY,
        example: "\"groot_warren\"",
        doc: "`groot_warren`: Groot–Warren modified velocity-Verlet (the only one).",
        hint: "",
    },
    KeyDesc {
        section: "run.integrator",
        key: "lambda",
        ty: Ty::Float,
        default: Default::Float(0.5),
        range: Range::above_upto(0.0, 1.0),
        example: "0.5",
        doc: "The Groot–Warren λ: the predicted velocity is v + λΔt a.",
        hint: "λ = 0.5 is plain velocity-Verlet; Groot and Warren recommend 0.65",
    },
    // [neighbour]
    KeyDesc {
        section: "neighbour",
        key: "skin",
        ty: Ty::Float,
        default: Default::Derived("0.1 × the largest kernel support 2h of all lattices"),
        range: Range::ge(0.0),
        example: "1.0",
        doc: "Verlet skin added to the largest support (the list cutoff); with moving particles \
              the cutoff must fit in every periodic box length.",
        hint: "0 rebuilds the list every step",
    },
    KeyDesc {
        section: "neighbour",
        key: "sort_every",
        ty: Ty::Int,
        default: Default::Int(20),
        range: Range::ge(0.0),
        example: "20",
        doc: "Re-sort the particles in space (cell order) every this many list rebuilds (0: never).",
        hint: "use 0 to never re-sort",
    },
    // [[event]]
    KeyDesc {
        section: "event",
        key: "at_time",
        ty: Ty::Float,
        default: Default::Optional("give exactly one of `at_time` and `at_step`"),
        range: Range::ge(0.0),
        example: "100.0",
        doc: "Time of the change (t = 0 at the start of the run, equilibration included): before \
              the first step starting at or after it; before the end of the run, \
              (equilibration_steps + steps) × dt.",
        hint: "times are counted from the start of the run",
    },
    KeyDesc {
        section: "event",
        key: "at_step",
        ty: Ty::Int,
        default: Default::Optional("give exactly one of `at_time` and `at_step`"),
        range: Range::ge(0.0),
        example: "10000",
        doc: "Step of the change (before step `at_step`, counted from 0 at the start of the run, \
              equilibration included); below equilibration_steps + steps.",
        hint: "steps are counted from 0 at the start of the run",
    },
    KeyDesc {
        section: "event",
        key: "set",
        ty: Ty::Sets,
        default: Default::Required,
        range: Range::ANY,
        example: "{ \"lattice.1.phi\" = 0.6 }",
        doc: "The new values, keyed by dotted path (quoted, or as nested tables): \
              `lattice.N.phi` (in [0, 1]) and `lattice.N.wall_velocity` of a wall lattice N, \
              `fluid.body_force`; each is checked like the key itself.",
        hint: "",
    },
    // [output]
    KeyDesc {
        section: "output",
        key: "histogram_bins",
        ty: Ty::Int,
        default: Default::Int(60),
        range: Range::within(2.0, 10000.0),
        example: "60",
        doc: "Number of bins of the φ histograms.",
        hint: "60 bins resolve the distributions of the paper's Fig. 4b",
    },
    KeyDesc {
        section: "output",
        key: "xyz_every",
        ty: Ty::Int,
        default: Default::Int(0),
        range: Range::ge(0.0),
        example: "100",
        doc: "Append a frame to `OUT/trajectory.xyz` (extended XYZ, read by OVITO and ASE: \
              lattice, pbc, species `F`/`W`, tag, position, mass, h, φ, velocity, ρ per particle, \
              in tag order) every this many steps (0: no XYZ trajectory).",
        hint: "0 turns the XYZ trajectory off",
    },
    KeyDesc {
        section: "output",
        key: "vtk_every",
        ty: Ty::Int,
        default: Default::Int(0),
        range: Range::ge(0.0),
        example: "100",
        doc: "Write `OUT/vtk/frame_<step>.vtp` (VTK XML PolyData for ParaView: points with tag, \
              kind, mass, h, φ, ρ and velocity) every this many steps, listed with their times in \
              `OUT/trajectory.pvd` (0: no VTK frames).",
        hint: "0 turns the VTK frames off",
    },
    KeyDesc {
        section: "output",
        key: "h5md_every",
        ty: Ty::Int,
        default: Default::Int(0),
        range: Range::ge(0.0),
        example: "100",
        doc: "Append a frame to `OUT/trajectory.h5md` (H5MD 1.1 in HDF5: position, velocity, id \
              (tag), species (0 fluid, 1 wall), mass, φ, h, ρ under `/particles/all`, in tag \
              order; rows past a frame's particle count hold fill values) every this many steps \
              (0: none). Needs a mesomix built with the `h5md` feature (`cargo install --path \
              crates/cli --features h5md`, with the HDF5 library installed: Debian's \
              `libhdf5-dev`).",
        hint: "0 turns the H5MD trajectory off",
    },
    KeyDesc {
        section: "output",
        key: "checkpoint_every",
        ty: Ty::Int,
        default: Default::Int(0),
        range: Range::ge(0.0),
        example: "1000",
        doc: "Replace `OUT/checkpoint.mmx` (the full state, for `mesomix run FILE --restart \
              OUT/checkpoint.mmx`) every this many steps, atomically (written to a temporary \
              file, then renamed). A checkpoint is also written at the end of every run and when \
              the run is stopped by Ctrl-C or SIGTERM (0: only then).",
        hint: "0 writes a checkpoint only at the end and on Ctrl-C / SIGTERM",
    },
    KeyDesc {
        section: "output",
        key: "trajectory_phase",
        ty: Ty::Enum(TRAJECTORY_PHASES),
        default: Default::Str("production"),
        range: Range::ANY,
        example: "\"production\"",
        doc: "Which states the trajectory writers see: `production` (the states after \
              `equilibration_steps` steps and later) or `all` (from the initial state, step 0, \
              on). A frame is written at every step that is a multiple of `xyz_every` \
              (`vtk_every`), counted from the start of the run, equilibration included.",
        hint: "",
    },
    // [[profile]]
    KeyDesc {
        section: "profile",
        key: "axis",
        ty: Ty::Enum(AXIS_NAMES),
        default: Default::Required,
        range: Range::ANY,
        example: "\"z\"",
        doc: "Axis the bins run along.",
        hint: "",
    },
    KeyDesc {
        section: "profile",
        key: "bins",
        ty: Ty::Int,
        default: Default::Int(32),
        range: Range::ge(1.0),
        example: "32",
        doc: "Number of equal bins spanning the box along `axis`.",
        hint: "a profile needs at least one bin",
    },
    KeyDesc {
        section: "profile",
        key: "window",
        ty: Ty::Float,
        default: Default::Optional("not set: one window spanning the whole production"),
        range: Range::gt(0.0),
        example: "500.0",
        doc: "Average over consecutive windows of this length (time units); at least \
              `run.dt × run.sample_every`, so that every window holds a sample.",
        hint: "a window is a positive length of time",
    },
];

/// The cross-checks between keys, for the reference.
pub(crate) const CROSS_CHECKS: &[&str] = &[
    "Every lattice lies inside the box: `lo >= 0` and `hi <= box.lengths` on every axis \
     (tolerance 1e-9), and `hi > lo`.",
    "No two lattices overlap (their regions may touch but not share volume).",
    "The kernel support 2h of every lattice is at most the box length along every periodic axis.",
    "`run.sample_every <= run.steps`, and `run.steps × run.dt` is finite.",
    "All lattices together hold at most 10^9 particles.",
    "`concentration.scheme = \"off\"` switches the solute off; the other `[concentration]` keys \
     are still checked.",
    "`fluid.eos.exponent` is only given with `fluid.eos.kind = \"tait\"`.",
    "`[[lattice]] velocity = \"thermal\"` needs `run.motion = \"moving\"` (fixed particles \
     ignore velocities).",
    "With `run.motion = \"moving\"`: 5η/3 − ζ ≥ 0 (`fluid.bulk_viscosity` at most 5/3 of \
     `fluid.shear_viscosity`; the pair noise needs it, MODEL.md §5), and every periodic box \
     length is at least the neighbour-list cutoff, the largest kernel support 2h plus \
     `neighbour.skin`.",
    "Walls (`kind = \"wall\"`): `wall_axis`, `wall_plane` and `wall_velocity` only on walls; \
     `wall_axis` non-periodic (derived when exactly one box axis is non-periodic); `wall_plane` \
     in [0, box length] and not strictly inside the wall lattice (derived when the wall touches \
     a box face); the wall at least as thick along its axis as the largest kernel support 2h; \
     no `velocity = \"thermal\"`; `wall_velocity` along the plane; at least one fluid lattice, \
     and no fluid lattice overlapping a wall's side of its plane (where their extents in the \
     other two axes overlap).",
    "Nonzero `fluid.body_force` or `wall_velocity` (also set by an event) needs \
     `run.motion = \"moving\"`.",
    "Every `[[event]]` has exactly one of `at_time` and `at_step`, before the end of the run \
     ((equilibration_steps + steps) × dt, or step equilibration_steps + steps), and sets at \
     least one value; its lattice indices name existing wall lattices.",
    "`[[profile]] window` is at least `run.dt × run.sample_every`.",
    "`smoothing.variable = true` needs `run.motion = \"moving\"` (fixed particles keep their \
     lattice h).",
    "`[[interface]]` needs `run.motion = \"moving\"`; each has `center` in [0, box length] \
     along its `axis`, its whole zone span inside the box along a non-periodic axis (and no \
     wider than the box along a periodic one); the zone spans of two interfaces along the same \
     axis do not overlap (minimum image along a periodic axis); every fluid lattice's `mass` \
     and `alternate_mass` equal `fine_mass` or `split × fine_mass` of every interface (exactly; \
     walls are exempt). `smoothing.variable = true` is not required, but the paper uses it.",
];

/// The section called `name`.
pub(crate) fn section(name: &str) -> Option<&'static SectionDesc> {
    SECTIONS.iter().find(|s| s.name == name)
}

/// The sub-sections of section `name`, in order.
pub(crate) fn children_of(name: &str) -> impl Iterator<Item = &'static SectionDesc> + '_ {
    SECTIONS
        .iter()
        .filter(move |s| matches!(s.kind, SectionKind::Sub { parent, .. } if parent == name))
}

/// The sub-section `local` of section `parent` (`fluid`, `eos` → `fluid.eos`).
pub(crate) fn child(parent: &str, local: &str) -> Option<&'static SectionDesc> {
    children_of(parent).find(|s| s.local() == local)
}

/// The top-level sections (not the root, not sub-sections), in order.
pub(crate) fn top_sections() -> impl Iterator<Item = &'static SectionDesc> {
    SECTIONS.iter().filter(|s| {
        matches!(
            s.kind,
            SectionKind::Table { .. } | SectionKind::Tables { .. }
        )
    })
}

/// The names that may appear in section `name`: its keys, then its sub-sections' local names.
pub(crate) fn entries_of(name: &str) -> Vec<&'static str> {
    keys_of(name)
        .map(|k| k.key)
        .chain(children_of(name).map(|s| s.local()))
        .collect()
}

/// Where `key` belongs if it is not a key of section `section`: a sub-section of `section`
/// first (`sound_speed` in [fluid] belongs in [fluid.eos]), then any other section.
pub(crate) fn home_of(key: &str, section: &str) -> Option<&'static KeyDesc> {
    let child = KEYS.iter().find(|k| {
        k.key == key
            && section_of(k).is_some_and(
                |s| matches!(s.kind, SectionKind::Sub { parent, .. } if parent == section),
            )
    });
    child.or_else(|| KEYS.iter().find(|k| k.key == key && k.section != section))
}

fn section_of(k: &KeyDesc) -> Option<&'static SectionDesc> {
    section(k.section)
}

/// The keys of section `name`, in order.
pub(crate) fn keys_of(name: &str) -> impl Iterator<Item = &'static KeyDesc> + '_ {
    KEYS.iter().filter(move |k| k.section == name)
}

/// The key `key` of section `sec`.
pub(crate) fn key(sec: &str, key: &str) -> Option<&'static KeyDesc> {
    KEYS.iter().find(|k| k.section == sec && k.key == key)
}

/// Escape `|` for a Markdown table cell.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

/// The default column of the reference.
fn default_text(k: &KeyDesc) -> String {
    match k.default {
        Default::Required => "**required**".to_owned(),
        Default::Int(i) => format!("`{i}`"),
        Default::Float(f) => format!("`{}`", fmt_float(f)),
        Default::Str(s) => format!("`\"{s}\"`"),
        Default::Bool(b) => format!("`{b}`"),
        Default::Bools3(b) => format!("`[{}, {}, {}]`", b[0], b[1], b[2]),
        Default::Floats3(f) => format!(
            "`[{}, {}, {}]`",
            fmt_float(f[0]),
            fmt_float(f[1]),
            fmt_float(f[2])
        ),
        Default::Derived(how) | Default::Optional(how) => how.to_owned(),
    }
}

/// The "allowed" column of the reference.
fn allowed_text(k: &KeyDesc) -> String {
    match k.ty {
        Ty::Enum(values) => values
            .iter()
            .map(|v| format!("`\"{v}\"`"))
            .collect::<Vec<_>>()
            .join(", "),
        Ty::Bool => "`true`, `false`".to_owned(),
        Ty::Bools3 => "any".to_owned(),
        Ty::Sets => format!("settable: {SETTABLE}"),
        _ => {
            let r = k.range.describe().unwrap_or_else(|| "any".to_owned());
            if k.ty.is_vec3() && k.range.describe().is_some() {
                format!("each {r}")
            } else {
                r
            }
        }
    }
}

/// A Markdown user guide listing every key (type, default, allowed values, description), the
/// cross-checks and the override syntax. `docs/config.md` is this text.
pub fn reference_markdown() -> String {
    let mut out = String::new();
    out.push_str(
        "<!-- Generated by mesomix_config::reference_markdown(); do not edit by hand.\n     \
         Regenerate with: UPDATE_DOCS=1 cargo test -p mesomix-config --test config_reference -->\n\n",
    );
    out.push_str("# Configuration reference\n\n");
    out.push_str(
        "A run is described by one TOML file. Unknown keys and sections are errors; every \
         problem in a file is reported at once, with its line and column. Integers are accepted \
         wherever a float is expected.\n\n",
    );
    for s in SECTIONS {
        match s.kind {
            SectionKind::Root => out.push_str("## Top level\n\n"),
            SectionKind::Table { required } => {
                out.push_str(&format!(
                    "## `[{}]`{}\n\n",
                    s.name,
                    if required { " (required)" } else { "" }
                ));
            }
            SectionKind::Tables { required } => {
                out.push_str(&format!(
                    "## `[[{}]]` ({})\n\n",
                    s.name,
                    if required {
                        "at least one"
                    } else {
                        "any number"
                    }
                ));
            }
            SectionKind::Sub {
                inline: false,
                parent,
            } => {
                out.push_str(&format!("## `[{}]` (in `[{parent}]`)\n\n", s.name));
            }
            SectionKind::Sub {
                inline: true,
                parent,
            } => {
                out.push_str(&format!(
                    "## `{}` (inline table in `[{parent}]`)\n\n",
                    s.name
                ));
            }
        }
        out.push_str(s.doc);
        out.push_str("\n\n| Key | Type | Default | Allowed | Description |\n");
        out.push_str("|---|---|---|---|---|\n");
        for k in keys_of(s.name) {
            out.push_str(&format!(
                "| `{}` | {} | {} | {} | {} |\n",
                k.key,
                k.ty.name(),
                cell(&default_text(k)),
                cell(&allowed_text(k)),
                cell(k.doc)
            ));
        }
        for c in children_of(s.name) {
            let (ty, form) = match c.kind {
                SectionKind::Sub { inline: true, .. } => (
                    "inline table",
                    format!("`{} = {}`", c.local(), c.inline_example()),
                ),
                _ => ("table", format!("a `[{}]` header", c.name)),
            };
            out.push_str(&format!(
                "| `{}` | {ty} | see `{}` below | its keys | {} |\n",
                c.local(),
                c.name,
                cell(&format!("Written as {form}."))
            ));
        }
        out.push('\n');
    }
    out.push_str("## Cross-checks\n\n");
    for c in CROSS_CHECKS {
        out.push_str(&format!("- {c}\n"));
    }
    out.push_str("\n## Overrides\n\n");
    out.push_str(
        "Any key can be overridden from the command line as `KEY=VALUE`, with `KEY` a dotted \
         path: `run.steps=1000`, `kernel.kind=lucy`, `lattice.0.phi=0.3`, `fluid.eos.kind=tait`, \
         `run.integrator.lambda=0.65` (numeric components index arrays, from 0: `box.lengths.2=50`; `lattice.N` with N equal to the number of \
         lattices appends a new one, and so for `event.N` and `profile.N`; \
         `lattice.0.kind=wall`, `walls.beta_max_phi=1.5`, `event.0.at_time=100`; the values of \
         an event after `set.`: `event.0.set.lattice.2.phi=0.6`). `VALUE` is read as a TOML \
         value (integer, float, boolean, array, inline table) and otherwise taken as a plain \
         string. Only keys listed here can be set.\n\n",
    );
    out.push_str("## Example\n\nThe paper's Sec. IV case 1 at m = 25 (fixed particles), every key written out:\n\n```toml\n");
    out.push_str(EXAMPLE);
    out.push_str("```\n\n## Example with flow\n\nThe paper's Sec. IV case 2 at m = 100 (moving particles):\n\n```toml\n");
    out.push_str(FLOW_EXAMPLE);
    out.push_str("```\n\n## Example with walls\n\nThe paper's Sec. VI geometry in short: fluid between two walls along z, the upper wall's φ switched during the run, with a φ profile:\n\n```toml\n");
    out.push_str(WALL_EXAMPLE);
    out.push_str("```\n\n## Example with two resolutions\n\nThe paper's Sec. V: fine particles (m = 100) in z < 50, coarse ones (m = 200) above, two interfaces centred at 54.5 (fine below, zones [50, 59]) and 4.5 (fine above, zones [0, 9], next to the periodic boundary); variable smoothing length:\n\n```toml\n");
    out.push_str(MULTISCALE_EXAMPLE);
    out.push_str("```\n");
    out
}

/// A complete, valid configuration (the paper's Sec. IV case 1 at m = 25).
pub(crate) const EXAMPLE: &str = r#"version = 1

[box]
lengths = [25.0, 25.0, 25.0]
periodic = [true, true, true]

[fluid]
temperature = 1.0
molecule_mass = 1.0
diffusivity = 1.0
shear_viscosity = 0.0
bulk_viscosity = 0.0
body_force = [0.0, 0.0, 0.0]

[fluid.eos]
kind = "linear"
sound_speed = 5.0
density = 0.8
background_pressure = 20.0

[concentration]
scheme = "generic"
entropy = "binomial"
mobility = "harmonic"
bounds = "substep"
max_substep_depth = 30

[kernel]
kind = "cubic_spline"

[smoothing]
variable = false
h0 = 1.2

[[lattice]]
kind = "fluid"
lo = [0.0, 0.0, 0.0]
hi = [25.0, 25.0, 25.0]
cells = [8, 8, 8]
mass = 25.0
phi = 0.25
smoothing_length = 3.75
velocity = "zero"

[walls]
beta_max_velocity = 10.0
beta_max_phi = 3.0
guard = "reflect"

[run]
motion = "fixed"
dt = 0.01
equilibration_steps = 5000
steps = 100000
sample_every = 10
seed = 1
integrator = { kind = "groot_warren", lambda = 0.5 }

[neighbour]
skin = 0.75
sort_every = 20

[output]
histogram_bins = 60
xyz_every = 0
vtk_every = 0
h5md_every = 0
checkpoint_every = 0
trajectory_phase = "production"
"#;

/// A moving-particle configuration (the paper's Sec. IV case 2 at m = 100), defaults left out.
pub(crate) const FLOW_EXAMPLE: &str = r#"version = 1

[box]
lengths = [50.0, 50.0, 50.0]

[fluid]
shear_viscosity = 1.967
bulk_viscosity = 0.966

[fluid.eos]
kind = "linear"
sound_speed = 5.0
density = 0.8

[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [50.0, 50.0, 50.0]
cells = [10, 10, 10]
mass = 100.0
phi = 0.25
velocity = "thermal"
# smoothing_length: derived, 1.2 × 5 = 6

[run]
motion = "moving"
dt = 0.001
steps = 100000
integrator = { kind = "groot_warren", lambda = 0.5 }

[neighbour]
# skin: derived, 0.1 × 2h = 1.2
sort_every = 20
"#;

/// Walls, an event and a profile (the paper's Sec. VI geometry, shortened).
pub(crate) const WALL_EXAMPLE: &str = r#"version = 1

[box]
lengths = [50.0, 50.0, 140.0]
periodic = [true, true, false]

[concentration]
scheme = "paper"

[[lattice]]
kind = "wall"
lo = [0.0, 0.0, 0.0]
hi = [50.0, 50.0, 15.0]
cells = [10, 10, 3]
mass = 100.0
phi = 0.4
wall_axis = "z"
wall_plane = 15.0

[[lattice]]
lo = [0.0, 0.0, 15.0]
hi = [50.0, 50.0, 125.0]
cells = [10, 10, 22]
mass = 100.0
phi = 0.4

[[lattice]]
kind = "wall"
lo = [0.0, 0.0, 125.0]
hi = [50.0, 50.0, 140.0]
cells = [10, 10, 3]
mass = 100.0
phi = 0.4
# wall_axis: derived, "z" (the only non-periodic axis)
# wall_plane: derived, 125.0 (the face away from the box boundary)

[walls]
beta_max_velocity = 10.0
beta_max_phi = 3.0
guard = "reflect"

[run]
motion = "fixed"
dt = 0.01
steps = 100000
sample_every = 100

[[event]]
at_time = 100.0
set = { "lattice.2.phi" = 0.6 }

[[profile]]
axis = "z"
bins = 28
window = 500.0
"#;

/// Two resolutions in one periodic box (the paper's Sec. V), defaults left out.
pub(crate) const MULTISCALE_EXAMPLE: &str = r#"version = 1

[box]
lengths = [50.0, 50.0, 100.0]

[fluid]
shear_viscosity = 1.967
bulk_viscosity = 0.966

[smoothing]
variable = true
h0 = 1.2

[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [50.0, 50.0, 50.0]
cells = [10, 10, 10]
mass = 100.0
phi = 0.25
velocity = "thermal"

[[lattice]]
lo = [0.0, 0.0, 50.0]
hi = [50.0, 50.0, 100.0]
cells = [8, 8, 8]
mass = 200.0
phi = 0.25
velocity = "thermal"

[[interface]]
axis = "z"
center = 54.5
widths = [3.0, 3.0, 3.0]
fine_side = "below"
fine_mass = 100.0
split = 2

[[interface]]
axis = "z"
center = 4.5
fine_side = "above"
fine_mass = 100.0
# widths = [3.0, 3.0, 3.0], split = 2: the defaults

[run]
motion = "moving"
dt = 0.001
steps = 100000
"#;

#[cfg(test)]
mod tests {
    use mesomix_engine::spec::Scheme;

    #[test]
    fn the_scheme_names_are_the_enums_and_off() {
        let (off, rest) = SCHEMES.split_last().unwrap();
        assert_eq!(*off, SCHEME_OFF);
        assert_eq!(rest, Scheme::VARIANTS);
    }

    use super::*;

    #[test]
    fn every_key_belongs_to_a_known_section_and_is_unique() {
        for (i, k) in KEYS.iter().enumerate() {
            assert!(section(k.section).is_some(), "{}", k.key);
            assert!(
                KEYS[..i]
                    .iter()
                    .all(|o| (o.section, o.key) != (k.section, k.key)),
                "duplicate {}",
                k.dotted()
            );
        }
    }

    #[test]
    fn defaults_satisfy_their_own_ranges() {
        for k in KEYS {
            match k.default {
                Default::Int(i) => assert!(k.range.contains(i as f64), "{}", k.dotted()),
                Default::Float(f) => assert!(k.range.contains(f), "{}", k.dotted()),
                Default::Str(s) => {
                    let Ty::Enum(v) = k.ty else { panic!() };
                    assert!(v.contains(&s), "{}", k.dotted());
                }
                _ => {}
            }
        }
    }

    #[test]
    fn sub_sections_sit_in_top_level_tables() {
        for s in SECTIONS {
            if let SectionKind::Sub { parent, .. } = s.kind {
                let p = section(parent).expect("parent section");
                assert!(
                    matches!(p.kind, SectionKind::Table { .. }),
                    "{}: parent must be a [table]",
                    s.name
                );
                assert_eq!(s.name, format!("{parent}.{}", s.local()));
                assert!(
                    key(parent, s.local()).is_none(),
                    "{}: clashes with a key",
                    s.name
                );
                assert!(
                    keys_of(s.name).all(|k| k.default != Default::Required),
                    "{}: sub-sections have no required keys",
                    s.name
                );
            }
        }
        assert_eq!(child("fluid", "eos").unwrap().name, "fluid.eos");
        assert_eq!(
            section("run.integrator").unwrap().inline_example(),
            "{ kind = \"groot_warren\", lambda = 0.5 }"
        );
        assert_eq!(
            home_of("sound_speed", "fluid").unwrap().dotted(),
            "fluid.eos.sound_speed"
        );
        assert_eq!(
            home_of("kind", "run").unwrap().dotted(),
            "run.integrator.kind"
        );
        assert_eq!(home_of("dt", "fluid").unwrap().dotted(), "run.dt");
    }

    #[test]
    fn ranges_describe_themselves() {
        assert_eq!(Range::gt(0.0).describe().unwrap(), "> 0");
        assert_eq!(Range::ge(1.0).describe().unwrap(), ">= 1");
        assert_eq!(Range::within(0.0, 1.0).describe().unwrap(), "in [0, 1]");
        assert_eq!(Range::within(1.0, 1.0).describe().unwrap(), "1");
        assert_eq!(Range::above_upto(0.0, 1.0).describe().unwrap(), "in (0, 1]");
        assert!(Range::ANY.describe().is_none());
    }

    #[test]
    fn kernel_names_match_the_engine() {
        let names: Vec<&str> = mesomix_engine::kernel::KernelKind::ALL
            .iter()
            .map(|k| k.name())
            .collect();
        assert_eq!(names, KERNELS);
    }
}
