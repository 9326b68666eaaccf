//! Command-line overrides `KEY=VALUE`: parsing, checking against the schema, applying to a tree.

use std::sync::Arc;

use toml::de::DeValue;

use crate::problem::{ConfigError, Problem};
use crate::schema::{self, SectionKind, Ty};
use crate::suggest::closest;
use crate::tree::{Item, Node, Origin, Table, convert_value};

/// One component of an override's dotted key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Seg {
    /// A table key.
    Key(String),
    /// An array index (from 0).
    Index(usize),
}

/// One `KEY=VALUE` override, already checked against the schema (see [`parse_overrides`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    key: String,
    raw: Arc<str>,
    path: Vec<Seg>,
    value: Item,
}

impl Override {
    /// The dotted key, e.g. `lattice.0.phi`.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// The argument as given, `KEY=VALUE`.
    pub fn raw(&self) -> &str {
        &self.raw
    }
}

/// Parse `KEY=VALUE` arguments. `KEY` is a dotted path whose numeric components index arrays
/// (`lattice.0.phi`, `box.lengths.2`); it must name a key of the schema. `VALUE` is parsed as a
/// TOML value (integer, float, boolean, array, inline table) and otherwise taken as a plain
/// string (so `kernel.kind=lucy` works without quotes). Types and ranges are checked later, when
/// the override is applied by [`load_str`](crate::load_str).
///
/// Every malformed or unknown argument is reported, all at once.
pub fn parse_overrides(args: &[String]) -> Result<Vec<Override>, ConfigError> {
    let mut out = Vec::new();
    let mut problems = Vec::new();
    for arg in args {
        match parse_one(arg) {
            Ok(o) => out.push(o),
            Err(p) => problems.push(*p),
        }
    }
    if problems.is_empty() {
        Ok(out)
    } else {
        Err(ConfigError { problems })
    }
}

fn parse_one(arg: &str) -> Result<Override, Box<Problem>> {
    let Some((key, value)) = arg.split_once('=') else {
        return Err(Box::new(
            Problem::new(arg.trim(), format!("override `{arg}` has no `=`"))
                .with_help("write overrides as KEY=VALUE, e.g. run.steps=1000"),
        ));
    };
    let key = key.trim();
    let mut path = parse_path(key, arg)?;
    if let Some(i) = check_path(&path, key, arg)? {
        // The rest of the path names a value inside an `[[event]] set`: keep it as one dotted key
        // of that table (`event.0.set.lattice.2.phi` → key `lattice.2.phi` of `set`).
        let tail = dotted_with(&path[i + 1..], usize::MAX, "");
        path.truncate(i + 1);
        path.push(Seg::Key(tail));
    }
    let raw: Arc<str> = Arc::from(arg);
    let value_text = value.trim();
    let origin = Origin::Override(raw.clone());
    let value = match DeValue::parse(value_text) {
        Ok(v) => convert_value(&v, &|_| origin.clone()),
        Err(_) => Item {
            node: Node::Str(value_text.to_owned()),
            origin: origin.clone(),
        },
    };
    Ok(Override {
        key: key.to_owned(),
        raw,
        path,
        value,
    })
}

fn parse_path(key: &str, arg: &str) -> Result<Vec<Seg>, Box<Problem>> {
    if key.is_empty() {
        return Err(Box::new(
            Problem::new(arg, format!("override `{arg}` has an empty key"))
                .with_help("write overrides as KEY=VALUE, e.g. run.steps=1000"),
        ));
    }
    let mut path = Vec::new();
    for seg in key.split('.') {
        let valid = !seg.is_empty()
            && seg
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid {
            return Err(Box::new(
                Problem::new(key, format!("override `{arg}` has a malformed key"))
                    .with_help("keys are dotted paths of names and indices, e.g. lattice.0.phi"),
            ));
        }
        if seg.chars().all(|c| c.is_ascii_digit()) {
            match seg.parse::<usize>() {
                Ok(i) => path.push(Seg::Index(i)),
                Err(_) => {
                    return Err(Box::new(Problem::new(
                        key,
                        format!("index {seg} in override `{arg}` is too large"),
                    )));
                }
            }
        } else {
            path.push(Seg::Key(seg.to_owned()));
        }
    }
    Ok(path)
}

/// Render a path back to dotted form, replacing component `at` by `with`.
fn dotted_with(path: &[Seg], at: usize, with: &str) -> String {
    path.iter()
        .enumerate()
        .map(|(i, s)| match (i == at, s) {
            (true, _) => with.to_owned(),
            (false, Seg::Key(k)) => k.clone(),
            (false, Seg::Index(n)) => n.to_string(),
        })
        .collect::<Vec<_>>()
        .join(".")
}

/// Check that `path` names something the schema knows. Returns the index of an `[[event]] set`
/// key followed by more components (the dotted path of a value to change, checked on loading).
fn check_path(path: &[Seg], key: &str, arg: &str) -> Result<Option<usize>, Box<Problem>> {
    let unknown = |what: String, at: usize, candidates: Vec<&str>, fallback: String| {
        let word = match &path[at] {
            Seg::Key(k) => k.clone(),
            Seg::Index(n) => n.to_string(),
        };
        let help = closest(&word, candidates)
            .map(|c| format!("did you mean `{}`?", dotted_with(path, at, c)))
            .unwrap_or(fallback);
        Box::new(Problem::new(key, format!("{what} (in override `{arg}`)")).with_help(help))
    };
    let Seg::Key(first) = &path[0] else {
        return Err(unknown(
            format!("unknown key `{key}`"),
            0,
            vec![],
            "an override key starts with a section name, e.g. run.steps".to_owned(),
        ));
    };
    let top_level: Vec<&str> = schema::keys_of("")
        .map(|k| k.key)
        .chain(schema::top_sections().map(|s| s.name))
        .collect();
    if let Some(k) = schema::key("", first) {
        return if path.len() == 1 {
            Ok(None)
        } else {
            Err(Box::new(Problem::new(
                key,
                format!(
                    "`{}` is a single value and has no `{}` (in override `{arg}`)",
                    k.key,
                    dotted_with(&path[1..], usize::MAX, "")
                ),
            )))
        };
    }
    let Some(mut sec) = schema::top_sections().find(|s| s.name == first) else {
        return Err(unknown(
            format!("unknown key `{key}`"),
            0,
            top_level,
            format!("known sections: {}", known_sections()),
        ));
    };
    let mut i = 1;
    if matches!(sec.kind, SectionKind::Tables { .. }) {
        match path.get(1) {
            None => return Ok(None),
            Some(Seg::Index(_)) => i = 2,
            Some(Seg::Key(k)) => {
                return Err(Box::new(
                    Problem::new(
                        key,
                        format!("`{first}` is an array of tables; `{first}.{k}` needs an index (in override `{arg}`)"),
                    )
                    .with_help(format!("e.g. `{first}.0.{k}` for the first [[{first}]]")),
                ));
            }
        }
    }
    // Descend through sub-sections (`fluid.eos`, `run.integrator`) to the key.
    let desc = loop {
        let Some(seg) = path.get(i) else {
            return Ok(None);
        };
        let names = schema::entries_of(sec.name);
        let Seg::Key(name) = seg else {
            return Err(unknown(
                format!(
                    "`{}` is a table, not an array",
                    dotted_with(&path[..i], usize::MAX, "")
                ),
                i,
                vec![],
                format!("keys of {}: {}", sec.header(), names.join(", ")),
            ));
        };
        if let Some(sub) = schema::child(sec.name, name) {
            sec = sub;
            i += 1;
            continue;
        }
        let Some(desc) = schema::key(sec.name, name) else {
            let elsewhere = schema::home_of(name, sec.name).map(|k| {
                let home = schema::section(k.section).map_or(String::new(), |s| s.header());
                format!("`{}` belongs in {home}: {}", k.key, k.dotted())
            });
            let fallback = elsewhere
                .unwrap_or_else(|| format!("keys of {}: {}", sec.header(), names.join(", ")));
            return Err(unknown(format!("unknown key `{key}`"), i, names, fallback));
        };
        break desc;
    };
    match path.get(i + 1) {
        None => Ok(None),
        Some(_) if desc.ty == Ty::Sets => Ok(Some(i)),
        Some(Seg::Index(n)) if desc.ty.is_vec3() && path.len() == i + 2 => {
            if *n < 3 {
                Ok(None)
            } else {
                Err(Box::new(Problem::new(
                    key,
                    format!(
                        "index {n} is out of range: `{}` has 3 elements, 0 to 2 (in override `{arg}`)",
                        desc.key
                    ),
                )))
            }
        }
        Some(_) => Err(Box::new(Problem::new(
            key,
            format!(
                "`{}` is {} and has no `{}` (in override `{arg}`)",
                dotted_with(&path[..=i], usize::MAX, ""),
                desc.ty.a_name(),
                dotted_with(&path[i + 1..], usize::MAX, "")
            ),
        ))),
    }
}

fn known_sections() -> String {
    schema::top_sections()
        .map(|s| s.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Apply overrides to `root` in order; anything that cannot be applied becomes a problem.
pub(crate) fn apply(root: &mut Table, overrides: &[Override], problems: &mut Vec<Problem>) {
    for o in overrides {
        if let Err(message) = apply_one(root, "", &o.path, o.value.clone()) {
            problems.push(Problem::new(
                o.key.clone(),
                format!("cannot apply override `{}`: {message}", o.raw),
            ));
        }
    }
}

fn apply_one(table: &mut Table, prefix: &str, path: &[Seg], value: Item) -> Result<(), String> {
    let Some((Seg::Key(first), rest)) = path.split_first() else {
        return Err("the key must start with a name".to_owned());
    };
    let name = if prefix.is_empty() {
        first.clone()
    } else {
        format!("{prefix}.{first}")
    };
    if rest.is_empty() {
        table.set(first, value);
        return Ok(());
    }
    if table.get(first).is_none() {
        if matches!(rest, [Seg::Index(_)]) && !matches!(value.node, Node::Table(_)) {
            return Err(format!(
                "`{name}` is not set, so its elements cannot be set one by one; set the whole array"
            ));
        }
        let node = match rest[0] {
            Seg::Key(_) => Node::Table(Table::default()),
            Seg::Index(_) => Node::Array(Vec::new()),
        };
        table.set(
            first,
            Item {
                node,
                origin: Origin::Implicit,
            },
        );
    }
    let Some(entry) = table.get_mut(first) else {
        return Err(format!("`{name}` could not be created"));
    };
    descend(&mut entry.value, &name, rest, value)
}

fn descend(item: &mut Item, name: &str, path: &[Seg], value: Item) -> Result<(), String> {
    match (&mut item.node, &path[0]) {
        (Node::Table(t), Seg::Key(_)) => apply_one(t, name, path, value),
        (Node::Array(a), Seg::Index(i)) => {
            let i = *i;
            let len = a.len();
            if i > len || (i == len && !(path.len() > 1 || matches!(value.node, Node::Table(_)))) {
                return Err(format!(
                    "`{name}` has {len} element{}, so index {i} is out of range{}",
                    crate::tree::plural(len),
                    if path.len() > 1 {
                        format!(" (use {len} to append a new entry)")
                    } else {
                        String::new()
                    }
                ));
            }
            if i == len {
                a.push(Item {
                    node: Node::Table(Table::default()),
                    origin: Origin::Implicit,
                });
            }
            let elem = &mut a[i];
            if path.len() == 1 {
                *elem = value;
                Ok(())
            } else {
                descend(elem, &format!("{name}.{i}"), &path[1..], value)
            }
        }
        (node, Seg::Key(_)) => Err(format!("`{name}` is {}, not a table", node.describe())),
        (node, Seg::Index(_)) => Err(format!("`{name}` is {}, not an array", node.describe())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(a: &[&str]) -> Vec<String> {
        a.iter().map(|s| (*s).to_owned()).collect()
    }

    fn one(a: &str) -> Override {
        parse_overrides(&args(&[a])).unwrap().remove(0)
    }

    fn err(a: &str) -> Problem {
        parse_overrides(&args(&[a])).unwrap_err().problems.remove(0)
    }

    #[test]
    fn values_are_toml_or_plain_strings() {
        assert_eq!(one("run.steps=1000").value.node, Node::Int(1000));
        assert_eq!(one("run.dt=1e-3").value.node, Node::Float(1e-3));
        assert_eq!(one("box.periodic.2=false").value.node, Node::Bool(false));
        assert_eq!(
            one("kernel.kind=lucy").value.node,
            Node::Str("lucy".to_owned())
        );
        assert_eq!(
            one("kernel.kind=\"lucy\"").value.node,
            Node::Str("lucy".to_owned())
        );
        assert_eq!(
            one("kernel.kind = lucy ").value.node,
            Node::Str("lucy".to_owned())
        );
        let Node::Array(a) = one("box.lengths=[10, 20.5, 30]").value.node else {
            panic!()
        };
        assert_eq!(a.len(), 3);
        assert!(matches!(
            one("lattice.0={phi = 0.5}").value.node,
            Node::Table(_)
        ));
        assert_eq!(one("run.dt=").value.node, Node::Str(String::new()));
        assert_eq!(one("run.dt=a=b").value.node, Node::Str("a=b".to_owned()));
    }

    #[test]
    fn paths_index_arrays() {
        let o = one("lattice.0.phi=0.3");
        assert_eq!(
            o.path,
            vec![
                Seg::Key("lattice".into()),
                Seg::Index(0),
                Seg::Key("phi".into())
            ]
        );
        assert_eq!(o.key(), "lattice.0.phi");
        assert_eq!(o.raw(), "lattice.0.phi=0.3");
        assert_eq!(one("box.lengths.2=5").path.len(), 3);
        one("lattice=[]");
        one("version=1");
        one("run={dt = 0.1}");
    }

    #[test]
    fn unknown_keys_are_problems_with_suggestions() {
        let p = err("run.stpes=5");
        assert_eq!(p.key, "run.stpes");
        assert!(
            p.message.contains("unknown key `run.stpes`"),
            "{}",
            p.message
        );
        assert_eq!(p.help.as_deref(), Some("did you mean `run.steps`?"));
        assert_eq!(
            err("rn.steps=5").help.as_deref(),
            Some("did you mean `run.steps`?")
        );
        assert_eq!(
            err("lattice.1.ph=5").help.as_deref(),
            Some("did you mean `lattice.1.phi`?")
        );
        assert!(err("fluid.dt=5").help.unwrap().contains("[run]"));
        assert!(err("nothing.at.all=1").message.contains("unknown key"));
    }

    #[test]
    fn malformed_arguments_are_problems() {
        assert!(err("run.steps").message.contains("has no `="));
        assert!(err("=5").message.contains("empty key"));
        assert!(err("run..steps=5").message.contains("malformed"));
        assert!(err("run.steps.0=5").message.contains("has no `0`"));
        assert!(err("box.lengths.3=5").message.contains("out of range"));
        assert!(err("lattice.phi=5").message.contains("needs an index"));
        assert!(err("version.x=1").message.contains("single value"));
        assert!(err("0=1").message.contains("unknown key"));
        assert!(err("run.0=1").message.contains("not an array"));
        assert!(
            err("lattice.99999999999999999999999.phi=1")
                .message
                .contains("too large")
        );
    }

    #[test]
    fn all_bad_arguments_are_reported_together() {
        let e = parse_overrides(&args(&["run.stpes=5", "run.dt=1", "bogus"])).unwrap_err();
        assert_eq!(e.problems.len(), 2);
    }

    #[test]
    fn applying_creates_sections_and_appends_lattices() {
        let mut root = Table::default();
        let mut problems = Vec::new();
        let o = parse_overrides(&args(&[
            "run.steps=10",
            "lattice.0.phi=0.5",
            "lattice.1.phi=0.25",
            "lattice.3.phi=0.25",
            "box.lengths.0=3",
        ]))
        .unwrap();
        apply(&mut root, &o, &mut problems);
        let Node::Table(run) = &root.get("run").unwrap().value.node else {
            panic!()
        };
        assert_eq!(run.get("steps").unwrap().value.node, Node::Int(10));
        let Node::Array(l) = &root.get("lattice").unwrap().value.node else {
            panic!()
        };
        assert_eq!(l.len(), 2);
        assert_eq!(problems.len(), 2, "{problems:?}");
        assert!(
            problems[0].message.contains("use 2 to append"),
            "{problems:?}"
        );
        assert!(
            problems[1].message.contains("`box.lengths` is not set"),
            "{problems:?}"
        );
    }
}
