//! The one definition of every configuration key: used by validation, by override checking and
//! by the generated reference (`docs/config.md`).

use super::tree::fmt_float;

/// The type of a key's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Ty {
    /// A TOML integer.
    Int,
    /// A TOML float (integers are accepted too).
    Float,
    /// A string from a fixed list.
    Enum(&'static [&'static str]),
    /// An array of exactly three floats (integers accepted).
    Floats3,
    /// An array of exactly three integers.
    Ints3,
    /// An array of exactly three booleans.
    Bools3,
}

impl Ty {
    /// The name used in messages and in the reference.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Int => "integer",
            Self::Float => "float",
            Self::Enum(_) => "string",
            Self::Floats3 => "array of 3 floats",
            Self::Ints3 => "array of 3 integers",
            Self::Bools3 => "array of 3 booleans",
        }
    }

    /// With the indefinite article.
    pub(crate) fn a_name(self) -> String {
        match self {
            Self::Int => "an integer".to_owned(),
            Self::Enum(_) => "a string".to_owned(),
            Self::Float => "a float".to_owned(),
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
    /// Three booleans.
    Bools3([bool; 3]),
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
    /// A `[[name]]` array of tables with at least one entry.
    Tables,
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
            Some(SectionKind::Tables) => format!("{}.N.{}", self.section, self.key),
            Some(SectionKind::Table { .. }) => format!("{}.{}", self.section, self.key),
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
        name: "lattice",
        kind: SectionKind::Tables,
        doc: "Particle lattices, one `[[lattice]]` each (at least one): a cell-centred simple-cubic \
              lattice of particles filling `[lo, hi)`. Tags are assigned in file order.",
    },
    SectionDesc {
        name: "run",
        kind: SectionKind::Table { required: true },
        doc: "Time stepping and sampling.",
    },
    SectionDesc {
        name: "output",
        kind: SectionKind::Table { required: false },
        doc: "What the run writes.",
    },
];

/// The `[concentration] scheme` values.
pub(crate) const SCHEMES: &[&str] = &["generic", "paper", "off"];
/// The `[concentration] entropy` values.
pub(crate) const ENTROPIES: &[&str] = &["binomial", "stirling"];
/// The `[concentration] mobility` values.
pub(crate) const MOBILITIES: &[&str] = &["harmonic", "arithmetic"];
/// The `[concentration] bounds` values.
pub(crate) const BOUNDS: &[&str] = &["substep", "stop"];
/// The `[kernel] kind` values (the engine's `KernelKind::name`s).
pub(crate) const KERNELS: &[&str] = &["cubic_spline", "lucy", "wendland_c2"];
/// The `[run] motion` values.
pub(crate) const MOTIONS: &[&str] = &["fixed", "moving"];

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
        range: Range::gt(0.0),
        example: "1.0",
        doc: "Temperature T.",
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
    // [[lattice]]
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
        doc: "Initial solute mass fraction φ of each particle.",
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
        doc: "Smoothing length h of each particle; the kernel support is 2h.",
        hint: "leave it out to get 1.2 × the lattice spacing (56 neighbours)",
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
        key: "dt",
        ty: Ty::Float,
        default: Default::Required,
        range: Range::gt(0.0),
        example: "0.01",
        doc: "Time step Δt.",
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
];

/// The section called `name`.
pub(crate) fn section(name: &str) -> Option<&'static SectionDesc> {
    SECTIONS.iter().find(|s| s.name == name)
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
        Default::Bools3(b) => format!("`[{}, {}, {}]`", b[0], b[1], b[2]),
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
        Ty::Bools3 => "any".to_owned(),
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
        "<!-- Generated by mesomix_io::config::reference_markdown(); do not edit by hand.\n     \
         Regenerate with: UPDATE_DOCS=1 cargo test -p mesomix-io --test config_reference -->\n\n",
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
            SectionKind::Tables => {
                out.push_str(&format!("## `[[{}]]` (at least one)\n\n", s.name));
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
        out.push('\n');
    }
    out.push_str("## Cross-checks\n\n");
    for c in CROSS_CHECKS {
        out.push_str(&format!("- {c}\n"));
    }
    out.push_str("\n## Overrides\n\n");
    out.push_str(
        "Any key can be overridden from the command line as `KEY=VALUE`, with `KEY` a dotted \
         path: `run.steps=1000`, `kernel.kind=lucy`, `lattice.0.phi=0.3` (numeric components \
         index arrays, from 0: `box.lengths.2=50`; `lattice.N` with N equal to the number of \
         lattices appends a new one). `VALUE` is read as a TOML value (integer, float, boolean, \
         array, inline table) and otherwise taken as a plain string. Only keys listed here can \
         be set.\n\n",
    );
    out.push_str("## Example\n\n```toml\n");
    out.push_str(EXAMPLE);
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

[concentration]
scheme = "generic"
entropy = "binomial"
mobility = "harmonic"
bounds = "substep"
max_substep_depth = 30

[kernel]
kind = "cubic_spline"

[[lattice]]
lo = [0.0, 0.0, 0.0]
hi = [25.0, 25.0, 25.0]
cells = [8, 8, 8]
mass = 25.0
phi = 0.25
smoothing_length = 3.75

[run]
motion = "fixed"
dt = 0.01
equilibration_steps = 5000
steps = 100000
sample_every = 10
seed = 1

[output]
histogram_bins = 60
"#;

#[cfg(test)]
mod tests {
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
    fn ranges_describe_themselves() {
        assert_eq!(Range::gt(0.0).describe().unwrap(), "> 0");
        assert_eq!(Range::ge(1.0).describe().unwrap(), ">= 1");
        assert_eq!(Range::within(0.0, 1.0).describe().unwrap(), "in [0, 1]");
        assert_eq!(Range::within(1.0, 1.0).describe().unwrap(), "1");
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
