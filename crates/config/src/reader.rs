//! A typed reader over the tree: reads each section against its key descriptors, fills in
//! defaults and records every problem instead of stopping at the first.

use crate::problem::Problem;
use crate::schema::{self, Default, KeyDesc, SectionDesc, SectionKind, Ty};
use crate::suggest::closest;
use crate::tree::{Entry, Item, Node, Origin, Table, fmt_float, quote};

/// A checked value of one key.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Tv {
    Int(i64),
    Float(f64),
    Bool(bool),
    Enum(&'static str),
    Floats3([f64; 3]),
    Ints3([i64; 3]),
    Bools3([bool; 3]),
    /// The values of an `[[event]] set`, in source order.
    Sets(Vec<Assign>),
}

/// What an `[[event]] set` entry changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Target {
    /// `lattice.N.phi`.
    Phi(usize),
    /// `lattice.N.wall_velocity`.
    WallVelocity(usize),
    /// `fluid.body_force`.
    BodyForce,
}

impl Target {
    /// The dotted path, e.g. `lattice.2.phi`.
    pub(crate) fn path(self) -> String {
        match self {
            Self::Phi(n) => format!("lattice.{n}.phi"),
            Self::WallVelocity(n) => format!("lattice.{n}.wall_velocity"),
            Self::BodyForce => "fluid.body_force".to_owned(),
        }
    }

    /// The key descriptor whose type and range the value must satisfy.
    fn desc(self) -> Option<&'static KeyDesc> {
        match self {
            Self::Phi(_) => schema::key("lattice", "phi"),
            Self::WallVelocity(_) => schema::key("lattice", "wall_velocity"),
            Self::BodyForce => schema::key("fluid", "body_force"),
        }
    }

    /// Parse a dotted path (`lattice.2.phi`, `fluid.body_force`).
    fn parse(path: &str) -> Option<Self> {
        let segs: Vec<&str> = path.split('.').collect();
        match segs.as_slice() {
            ["fluid", "body_force"] => Some(Self::BodyForce),
            ["lattice", n, key] if !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()) => {
                let n: usize = n.parse().ok()?;
                match *key {
                    "phi" => Some(Self::Phi(n)),
                    "wall_velocity" => Some(Self::WallVelocity(n)),
                    _ => None,
                }
            }
            _ => None,
        }
    }
}

/// One checked entry of an `[[event]] set`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Assign {
    /// What it changes.
    pub(crate) target: Target,
    /// Where its key was written.
    pub(crate) key_origin: Origin,
    /// The checked value (a float for `phi`, three floats otherwise).
    pub(crate) val: Val,
}

impl Tv {
    /// The value as TOML text.
    pub(crate) fn to_toml(&self) -> String {
        match self {
            Self::Int(i) => i.to_string(),
            Self::Float(f) => fmt_float(*f),
            Self::Bool(b) => b.to_string(),
            Self::Enum(s) => format!("\"{s}\""),
            Self::Floats3(a) => format!(
                "[{}, {}, {}]",
                fmt_float(a[0]),
                fmt_float(a[1]),
                fmt_float(a[2])
            ),
            Self::Ints3(a) => format!("[{}, {}, {}]", a[0], a[1], a[2]),
            Self::Bools3(a) => format!("[{}, {}, {}]", a[0], a[1], a[2]),
            Self::Sets(sets) => {
                let pairs: Vec<String> = sets
                    .iter()
                    .map(|a| format!("\"{}\" = {}", a.target.path(), a.val.tv.to_toml()))
                    .collect();
                format!("{{ {} }}", pairs.join(", "))
            }
        }
    }
}

/// A checked value and where it (and, for arrays, each element) came from.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Val {
    pub(crate) tv: Tv,
    pub(crate) origin: Origin,
    /// Origins of the three elements of an array value (the array's own origin otherwise).
    pub(crate) elems: [Origin; 3],
}

impl Val {
    /// Where element `k` came from.
    pub(crate) fn elem(&self, k: usize) -> &Origin {
        self.elems.get(k).unwrap_or(&self.origin)
    }
}

/// The checked values of one section (or one `[[lattice]]` entry); keys with problems are absent.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Values {
    /// The dotted prefix of the keys, e.g. `run` or `lattice.0` (empty at the top level).
    pub(crate) prefix: String,
    pub(crate) vals: Vec<(&'static str, Val)>,
}

impl Values {
    /// The value of `key`.
    pub(crate) fn get(&self, key: &str) -> Option<&Val> {
        self.vals.iter().find(|(k, _)| *k == key).map(|(_, v)| v)
    }

    /// Set (or replace) the value of `key`.
    pub(crate) fn set(&mut self, key: &'static str, val: Val) {
        if let Some(slot) = self.vals.iter_mut().find(|(k, _)| *k == key) {
            slot.1 = val;
        } else {
            self.vals.push((key, val));
        }
    }

    /// The dotted name of `key` in this section.
    pub(crate) fn dotted(&self, key: &str) -> String {
        if self.prefix.is_empty() {
            key.to_owned()
        } else {
            format!("{}.{key}", self.prefix)
        }
    }

    /// Integer value.
    pub(crate) fn int(&self, key: &str) -> Option<i64> {
        match self.get(key)?.tv {
            Tv::Int(i) => Some(i),
            _ => None,
        }
    }

    /// Float value.
    pub(crate) fn float(&self, key: &str) -> Option<f64> {
        match self.get(key)?.tv {
            Tv::Float(f) => Some(f),
            _ => None,
        }
    }

    /// Boolean value.
    pub(crate) fn bool(&self, key: &str) -> Option<bool> {
        match self.get(key)?.tv {
            Tv::Bool(b) => Some(b),
            _ => None,
        }
    }

    /// Enumerated value.
    pub(crate) fn name(&self, key: &str) -> Option<&'static str> {
        match self.get(key)?.tv {
            Tv::Enum(s) => Some(s),
            _ => None,
        }
    }

    /// Three floats.
    pub(crate) fn floats3(&self, key: &str) -> Option<[f64; 3]> {
        match self.get(key)?.tv {
            Tv::Floats3(a) => Some(a),
            _ => None,
        }
    }

    /// Three integers.
    pub(crate) fn ints3(&self, key: &str) -> Option<[i64; 3]> {
        match self.get(key)?.tv {
            Tv::Ints3(a) => Some(a),
            _ => None,
        }
    }

    /// Three booleans.
    pub(crate) fn bools3(&self, key: &str) -> Option<[bool; 3]> {
        match self.get(key)?.tv {
            Tv::Bools3(a) => Some(a),
            _ => None,
        }
    }

    /// The entries of an `[[event]] set`.
    pub(crate) fn sets(&self, key: &str) -> Option<&[Assign]> {
        match &self.get(key)?.tv {
            Tv::Sets(a) => Some(a),
            _ => None,
        }
    }

    /// Where `key` came from (`Implicit` if absent).
    pub(crate) fn origin(&self, key: &str) -> Origin {
        self.get(key).map_or(Origin::Implicit, |v| v.origin.clone())
    }

    /// Whether `key` was written in the file or an override (not a default or derived value).
    pub(crate) fn given(&self, key: &str) -> bool {
        self.get(key).is_some_and(|v| v.origin != Origin::Implicit)
    }
}

/// Collects problems while reading.
#[derive(Debug, Default)]
pub(crate) struct Ctx {
    pub(crate) problems: Vec<Problem>,
}

impl Ctx {
    /// Record a problem about `key` whose value came from `origin`.
    pub(crate) fn report(
        &mut self,
        key: impl Into<String>,
        origin: &Origin,
        message: impl Into<String>,
        help: Option<String>,
    ) {
        let mut message = message.into();
        if let Origin::Override(raw) = origin {
            message.push_str(&format!(" (from override `{raw}`)"));
        }
        self.problems.push(
            Problem::new(key, message)
                .with_help_opt(help)
                .with_span(origin.span()),
        );
    }

    /// Whether a problem about `key` has been recorded (its value was unusable, so a check or a
    /// derived default that needs it is skipped rather than reported twice).
    pub(crate) fn reported(&self, key: &str) -> bool {
        self.problems.iter().any(|p| p.key == key)
    }

    /// Read the top-level keys of `root` and report unknown top-level entries.
    pub(crate) fn read_root(&mut self, root: &Table) -> Values {
        let names: Vec<&str> = schema::keys_of("")
            .map(|k| k.key)
            .chain(schema::top_sections().map(|s| s.name))
            .collect();
        for e in &root.entries {
            if !names.contains(&e.key.as_str()) {
                let what = if matches!(e.value.node, Node::Table(_)) {
                    format!("unknown section `[{}]`", e.key)
                } else {
                    format!("unknown key `{}`", e.key)
                };
                let help = closest(&e.key, names.iter().copied())
                    .map(|c| format!("did you mean `{c}`?"))
                    .or_else(|| elsewhere(&e.key, ""))
                    .unwrap_or_else(|| format!("known sections: {}", names[1..].join(", ")));
                self.report(e.key.clone(), &e.key_origin, what, Some(help));
            }
        }
        let mut vals = Values::default();
        for desc in schema::keys_of("") {
            if let Some(v) = self.read_key(
                desc,
                root.get(desc.key),
                &vals.prefix,
                "at the top of the file",
            ) {
                vals.set(desc.key, v);
            }
        }
        vals
    }

    /// Read a `[table]` section; `None` if it is missing and required, or not a table.
    pub(crate) fn read_table_section(&mut self, root: &Table, sec: &SectionDesc) -> Option<Values> {
        let required = matches!(sec.kind, SectionKind::Table { required: true });
        let empty = Table::default();
        // A sub-section is looked up in its parent's table; a parent that is not a table has
        // been reported already (reading the parent).
        let container = match sec.kind {
            SectionKind::Sub { parent, .. } => match root.get(parent).map(|e| &e.value.node) {
                None => &empty,
                Some(Node::Table(t)) => t,
                Some(_) => return None,
            },
            _ => root,
        };
        let table = match container.get(sec.local()) {
            None if required => {
                self.report(
                    sec.name,
                    &Origin::Implicit,
                    format!("missing required section `[{}]`", sec.name),
                    Some(format!(
                        "add a `[{}]` section with {}",
                        sec.name,
                        required_example(sec.name)
                    )),
                );
                return None;
            }
            None => &empty,
            Some(e) => match &e.value.node {
                Node::Table(t) => t,
                other => {
                    self.report(
                        sec.name,
                        &e.value.origin,
                        format!(
                            "expected a table `[{}]`, found {}",
                            sec.name,
                            other.describe()
                        ),
                        Some(match sec.kind {
                            SectionKind::Sub { inline: true, .. } => format!(
                                "`{}` is a table: write `{} = {}`",
                                sec.name,
                                sec.local(),
                                sec.inline_example()
                            ),
                            SectionKind::Sub { parent, .. } => {
                                let first = schema::keys_of(sec.name)
                                    .next()
                                    .map_or(String::new(), |k| format!("{} = {}, ", k.key, k.example));
                                format!(
                                    "`{}` is a table: write its keys under a `[{}]` header, or `{} = {{ {first}… }}` in [{parent}]",
                                    sec.name,
                                    sec.name,
                                    sec.local(),
                                )
                            }
                            _ => format!(
                                "write the keys of {} under a `[{}]` header",
                                sec.name, sec.name
                            ),
                        }),
                    );
                    return None;
                }
            },
        };
        Some(self.read_section(
            table,
            sec,
            sec.name.to_owned(),
            &format!("to [{}]", sec.name),
        ))
    }

    /// Read the `[[lattice]]`-style array of tables; one `Values` per entry that is a table.
    pub(crate) fn read_tables_section(
        &mut self,
        root: &Table,
        sec: &SectionDesc,
    ) -> Option<Vec<Values>> {
        let name = sec.name;
        let required = matches!(sec.kind, SectionKind::Tables { required: true });
        let help_add = Some(format!(
            "add at least one `[[{name}]]` with {}",
            required_example(name)
        ));
        let Some(e) = root.get(name) else {
            if !required {
                return Some(Vec::new());
            }
            self.report(
                name,
                &Origin::Implicit,
                format!("missing required section `[[{name}]]`"),
                help_add,
            );
            return None;
        };
        let items = match &e.value.node {
            Node::Array(items) => items,
            Node::Table(_) => {
                self.report(
                    name,
                    &e.key_origin,
                    format!(
                        "expected an array of tables `[[{name}]]`, found a single table `[{name}]`"
                    ),
                    Some(format!(
                        "write `[[{name}]]` (double brackets), once per {name}"
                    )),
                );
                return None;
            }
            other => {
                self.report(
                    name,
                    &e.value.origin,
                    format!(
                        "expected an array of tables `[[{name}]]`, found {}",
                        other.describe()
                    ),
                    help_add,
                );
                return None;
            }
        };
        if items.is_empty() && required {
            self.report(
                name,
                &e.value.origin,
                format!("at least one `[[{name}]]` is required, found none"),
                help_add,
            );
            return None;
        }
        let mut out = Vec::new();
        let mut all_tables = true;
        for (i, item) in items.iter().enumerate() {
            let prefix = format!("{name}.{i}");
            match &item.node {
                Node::Table(t) => {
                    let where_ = format!("to the {} [[{name}]] ({prefix})", ordinal(i + 1));
                    out.push(self.read_section(t, sec, prefix, &where_));
                }
                other => {
                    all_tables = false;
                    self.report(
                        prefix,
                        &item.origin,
                        format!("expected a table, found {}", other.describe()),
                        Some(format!(
                            "every element of `{name}` is a table of {name} keys"
                        )),
                    );
                }
            }
        }
        all_tables.then_some(out)
    }

    /// Read the keys of one table against the section's descriptors.
    fn read_section(
        &mut self,
        table: &Table,
        sec: &SectionDesc,
        prefix: String,
        where_: &str,
    ) -> Values {
        let names = schema::entries_of(sec.name);
        for e in &table.entries {
            if !names.contains(&e.key.as_str()) {
                let dotted = format!("{prefix}.{}", e.key);
                let help = closest(&e.key, names.iter().copied())
                    .map(|c| format!("did you mean `{prefix}.{c}`?"))
                    .or_else(|| elsewhere(&e.key, sec.name))
                    .unwrap_or_else(|| format!("keys of {}: {}", sec.header(), names.join(", ")));
                self.report(
                    dotted.clone(),
                    &e.key_origin,
                    format!("unknown key `{dotted}`"),
                    Some(help),
                );
            }
        }
        let mut vals = Values {
            prefix,
            vals: Vec::new(),
        };
        for desc in schema::keys_of(sec.name) {
            if let Some(v) = self.read_key(desc, table.get(desc.key), &vals.prefix, where_) {
                vals.set(desc.key, v);
            }
        }
        vals
    }

    /// Read one key: its value, or its default, or a problem.
    fn read_key(
        &mut self,
        desc: &KeyDesc,
        entry: Option<&Entry>,
        prefix: &str,
        where_: &str,
    ) -> Option<Val> {
        let dotted = if prefix.is_empty() {
            desc.key.to_owned()
        } else {
            format!("{prefix}.{}", desc.key)
        };
        let Some(entry) = entry else {
            let tv = match desc.default {
                Default::Required => {
                    self.report(
                        dotted.clone(),
                        &Origin::Implicit,
                        format!("missing required key `{dotted}`"),
                        Some(format!("add `{} = {}` {where_}", desc.key, desc.example)),
                    );
                    return None;
                }
                Default::Derived(_) | Default::Optional(_) => return None,
                Default::Int(i) => Tv::Int(i),
                Default::Float(f) => Tv::Float(f),
                Default::Str(s) => Tv::Enum(s),
                Default::Bool(b) => Tv::Bool(b),
                Default::Bools3(b) => Tv::Bools3(b),
                Default::Floats3(f) => Tv::Floats3(f),
            };
            return Some(Val {
                tv,
                origin: Origin::Implicit,
                elems: [Origin::Implicit, Origin::Implicit, Origin::Implicit],
            });
        };
        let item = &entry.value;
        let example = || Some(format!("for example `{} = {}`", desc.key, desc.example));
        let tv = match desc.ty {
            Ty::Floats3 | Ty::Ints3 | Ty::Bools3 => {
                let Node::Array(elems) = &item.node else {
                    self.report(
                        dotted,
                        &item.origin,
                        format!(
                            "expected {}, found {}",
                            desc.ty.a_name(),
                            item.node.describe()
                        ),
                        example(),
                    );
                    return None;
                };
                if elems.len() != 3 {
                    self.report(
                        dotted,
                        &item.origin,
                        format!(
                            "expected {}, found {}",
                            desc.ty.a_name(),
                            item.node.describe()
                        ),
                        Some(format!(
                            "give one value per axis (x, y, z), e.g. `{} = {}`",
                            desc.key, desc.example
                        )),
                    );
                    return None;
                }
                let scalar = match desc.ty {
                    Ty::Floats3 => Ty::Float,
                    Ty::Ints3 => Ty::Int,
                    _ => Ty::Enum(&[]),
                };
                let mut ok = true;
                let mut f = [0.0; 3];
                let mut n = [0i64; 3];
                let mut b = [false; 3];
                for (k, el) in elems.iter().enumerate() {
                    let key_k = format!("{dotted}.{k}");
                    let got = if desc.ty == Ty::Bools3 {
                        match el.node {
                            Node::Bool(v) => {
                                b[k] = v;
                                true
                            }
                            _ => {
                                self.report(
                                    key_k,
                                    &el.origin,
                                    format!(
                                        "element [{k}]: expected a boolean, found {}",
                                        el.node.describe()
                                    ),
                                    example(),
                                );
                                false
                            }
                        }
                    } else {
                        match self.scalar(desc, scalar, el, &key_k, &format!("element [{k}] ")) {
                            Some(Tv::Float(v)) => {
                                f[k] = v;
                                true
                            }
                            Some(Tv::Int(v)) => {
                                n[k] = v;
                                true
                            }
                            _ => false,
                        }
                    };
                    ok &= got;
                }
                if !ok {
                    return None;
                }
                let origins = [
                    elems[0].origin.clone(),
                    elems[1].origin.clone(),
                    elems[2].origin.clone(),
                ];
                let tv = match desc.ty {
                    Ty::Floats3 => Tv::Floats3(f),
                    Ty::Ints3 => Tv::Ints3(n),
                    _ => Tv::Bools3(b),
                };
                return Some(Val {
                    tv,
                    origin: item.origin.clone(),
                    elems: origins,
                });
            }
            Ty::Sets => self.sets(desc, item, &dotted)?,
            scalar => self.scalar(desc, scalar, item, &dotted, "")?,
        };
        Some(Val {
            tv,
            origin: item.origin.clone(),
            elems: [
                item.origin.clone(),
                item.origin.clone(),
                item.origin.clone(),
            ],
        })
    }

    /// Read an `[[event]] set` table: every dotted path must be settable and its value must
    /// satisfy the key it names. Nested tables (`set = { lattice.2.phi = 0.6 }`) and quoted dotted
    /// keys (`set = { "lattice.2.phi" = 0.6 }`) are the same thing.
    fn sets(&mut self, desc: &KeyDesc, item: &Item, dotted: &str) -> Option<Tv> {
        let example = format!("for example `{} = {}`", desc.key, desc.example);
        let Node::Table(t) = &item.node else {
            self.report(
                dotted,
                &item.origin,
                format!(
                    "expected {} naming the values to change, found {}",
                    desc.ty.a_name(),
                    item.node.describe()
                ),
                Some(example),
            );
            return None;
        };
        let mut leaves = Vec::new();
        flatten(t, "", &mut leaves);
        if leaves.is_empty() {
            self.report(
                dotted,
                &item.origin,
                format!("{dotted} changes nothing; settable: {}", schema::SETTABLE),
                Some(example),
            );
            return None;
        }
        // The entries that check out are kept even if others do not, so that the cross-checks
        // of the event still run on them (the problems recorded here fail the load anyway).
        let mut out = Vec::new();
        for (path, key_origin, value) in leaves {
            let Some((target, kd)) = Target::parse(&path).and_then(|t| Some((t, t.desc()?))) else {
                let n = path
                    .split('.')
                    .nth(1)
                    .filter(|n| n.chars().all(|c| c.is_ascii_digit()) && !n.is_empty())
                    .unwrap_or("N");
                let candidates = [
                    format!("lattice.{n}.phi"),
                    format!("lattice.{n}.wall_velocity"),
                    "fluid.body_force".to_owned(),
                ];
                let help = closest(&path, candidates.iter().map(String::as_str))
                    .map(|c| format!("did you mean `{c}`?"))
                    .unwrap_or(example.clone());
                self.report(
                    format!("{dotted}.{path}"),
                    &key_origin,
                    format!(
                        "`{path}` cannot be changed by an event; settable: {}",
                        schema::SETTABLE
                    ),
                    Some(help),
                );
                continue;
            };
            let canonical = target.path();
            let prefix = match canonical.rsplit_once('.') {
                Some((head, _)) => format!("{dotted}.{head}"),
                None => dotted.to_owned(),
            };
            let entry = Entry {
                key: kd.key.to_owned(),
                key_origin: key_origin.clone(),
                value: value.clone(),
            };
            if let Some(val) = self.read_key(kd, Some(&entry), &prefix, "") {
                out.push(Assign {
                    target,
                    key_origin,
                    val,
                });
            }
        }
        Some(Tv::Sets(out))
    }

    /// Check one scalar (or array element, `what` = "element [k] ") of type `ty`.
    fn scalar(&mut self, desc: &KeyDesc, ty: Ty, item: &Item, key: &str, what: &str) -> Option<Tv> {
        let example = Some(format!("for example `{} = {}`", desc.key, desc.example));
        let wrong = |ctx: &mut Self, help: Option<String>| {
            ctx.report(
                key,
                &item.origin,
                format!(
                    "{what}expected {}, found {}",
                    ty.a_name(),
                    item.node.describe()
                ),
                help,
            );
            None
        };
        let x = match (ty, &item.node) {
            (Ty::Int, Node::Int(i)) => {
                let v = *i as f64;
                if self.in_range(desc, key, item, what, v, &i.to_string()) {
                    return Some(Tv::Int(*i));
                }
                return None;
            }
            (Ty::Int, Node::Float(f)) if f.is_finite() && *f == f.trunc() && f.abs() < 9e15 => {
                return wrong(
                    self,
                    Some(format!(
                        "write {} (without a decimal point or exponent)",
                        *f as i64
                    )),
                );
            }
            (Ty::Int | Ty::Float, Node::BigInt(s)) => {
                self.report(
                    key,
                    &item.origin,
                    format!("{what}the integer {s} does not fit in 64 bits"),
                    desc.range
                        .describe()
                        .map(|r| format!("{} must be {r}", desc.key)),
                );
                return None;
            }
            (Ty::Float, Node::Int(i)) => {
                let v = *i as f64;
                return self
                    .in_range(desc, key, item, what, v, &i.to_string())
                    .then_some(Tv::Float(v));
            }
            (Ty::Float, Node::Float(f)) => *f,
            (Ty::Bool, Node::Bool(b)) => return Some(Tv::Bool(*b)),
            (Ty::Bool, Node::Str(s)) if matches!(s.as_str(), "true" | "false") => {
                return wrong(
                    self,
                    Some(format!(
                        "write {s} without quotes, e.g. `{} = {s}`",
                        desc.key
                    )),
                );
            }
            (Ty::Enum(values), Node::Str(s)) => {
                if let Some(v) = values.iter().find(|v| **v == s.as_str()) {
                    return Some(Tv::Enum(v));
                }
                let list = values
                    .iter()
                    .map(|v| format!("\"{v}\""))
                    .collect::<Vec<_>>()
                    .join(", ");
                let help = closest(s, values.iter().copied())
                    .map(|c| format!("did you mean \"{c}\"?"))
                    .or(example);
                self.report(
                    key,
                    &item.origin,
                    format!("{what}unknown value {}; expected one of {list}", quote(s)),
                    help,
                );
                return None;
            }
            (Ty::Enum(values), _) => {
                let list = values
                    .iter()
                    .map(|v| format!("\"{v}\""))
                    .collect::<Vec<_>>()
                    .join(", ");
                return wrong(
                    self,
                    Some(format!(
                        "one of {list} (in quotes), e.g. `{} = {}`",
                        desc.key, desc.example
                    )),
                );
            }
            _ => return wrong(self, example),
        };
        if !x.is_finite() {
            self.report(
                key,
                &item.origin,
                format!("{what}must be a finite number, found {}", fmt_float(x)),
                example,
            );
            return None;
        }
        self.in_range(desc, key, item, what, x, &fmt_float(x))
            .then_some(Tv::Float(x))
    }

    /// Check `x` against the key's range, reporting if outside.
    fn in_range(
        &mut self,
        desc: &KeyDesc,
        key: &str,
        item: &Item,
        what: &str,
        x: f64,
        shown: &str,
    ) -> bool {
        if desc.range.contains(x) {
            return true;
        }
        let range = desc.range.describe().unwrap_or_default();
        let help = (!desc.hint.is_empty()).then(|| desc.hint.to_owned());
        self.report(
            key,
            &item.origin,
            format!("{what}must be {range}, found {shown}"),
            help,
        );
        false
    }
}

/// "`dt` belongs in [run]" if `key` is a key of another section than `section`.
fn elsewhere(key: &str, section: &str) -> Option<String> {
    {
        if let Some(s) = schema::section(key).filter(|s| !s.name.is_empty() && !section.is_empty())
        {
            let header = if matches!(s.kind, SectionKind::Tables { .. }) {
                format!("[[{key}]]")
            } else {
                format!("[{key}]")
            };
            return Some(format!(
                "`{key}` is a section of its own ({header}); here it is read as a key of [{section}] \
                 because it comes after that header: move it before the first section header"
            ));
        }
    }
    let sub = schema::SECTIONS.iter().find_map(|s| match s.kind {
        SectionKind::Sub { parent, .. } if parent != section && s.local() == key => {
            Some((parent, s))
        }
        _ => None,
    });
    if let Some((parent, s)) = sub {
        return Some(format!(
            "`{key}` is a sub-table of [{parent}]: write it as {}",
            s.header()
        ));
    }
    let k = schema::home_of(key, section)?;
    let home = schema::section(k.section)?;
    Some(match home.kind {
        SectionKind::Root => format!("`{key}` belongs at the top of the file, before any section"),
        SectionKind::Sub { inline: true, .. } => format!(
            "`{key}` belongs in {}: {} = {}",
            home.name,
            home.local(),
            home.inline_example()
        ),
        _ => format!("`{key}` belongs in {}", home.header()),
    })
}

/// The leaves of a table as dotted paths (nested tables joined with `.`), in source order.
fn flatten<'a>(t: &'a Table, prefix: &str, out: &mut Vec<(String, Origin, &'a Item)>) {
    for e in &t.entries {
        let path = if prefix.is_empty() {
            e.key.clone()
        } else {
            format!("{prefix}.{}", e.key)
        };
        match &e.value.node {
            Node::Table(sub) => flatten(sub, &path, out),
            _ => out.push((path, e.key_origin.clone(), &e.value)),
        }
    }
}

/// The required keys of a section with example values, one per line.
fn required_example(section: &str) -> String {
    schema::keys_of(section)
        .filter(|k| k.default == Default::Required)
        .map(|k| format!("`{} = {}`", k.key, k.example))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `1st`, `2nd`, `3rd`, `4th`, … `11th`, `21st`.
fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinals() {
        let got: Vec<String> = [1, 2, 3, 4, 11, 12, 13, 21, 22, 101, 111]
            .map(ordinal)
            .into();
        assert_eq!(
            got,
            [
                "1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "101st",
                "111th"
            ]
        );
    }
}
