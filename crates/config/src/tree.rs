//! A small owned TOML tree whose every value remembers where it came from (a byte range of the
//! file, or an override), so that problems found later can point at it.

use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// Where a value came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Origin {
    /// A byte range in the configuration text.
    File(Range<usize>),
    /// An override; the argument as given (`KEY=VALUE`).
    Override(std::sync::Arc<str>),
    /// Created implicitly (e.g. a section table an override had to create).
    Implicit,
}

impl Origin {
    /// The source span, if the value came from the file.
    pub(crate) fn span(&self) -> Option<Range<usize>> {
        match self {
            Self::File(r) => Some(r.clone()),
            _ => None,
        }
    }
}

/// A value with its origin.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Item {
    pub(crate) node: Node,
    pub(crate) origin: Origin,
}

/// A TOML value.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Node {
    Table(Table),
    Array(Vec<Item>),
    Int(i64),
    /// An integer literal that does not fit in an i64 (kept as written).
    BigInt(String),
    Float(f64),
    Bool(bool),
    Str(String),
    Datetime(String),
}

impl Node {
    /// What a user would call this kind of value, with the value itself for scalars.
    pub(crate) fn describe(&self) -> String {
        match self {
            Self::Table(_) => "a table".to_owned(),
            Self::Array(a) => format!("an array of {} element{}", a.len(), plural(a.len())),
            Self::Int(i) => format!("the integer {i}"),
            Self::BigInt(s) => format!("the integer {s}"),
            Self::Float(f) => format!("the float {}", fmt_float(*f)),
            Self::Bool(b) => format!("the boolean {b}"),
            Self::Str(s) => format!("the string {}", quote(s)),
            Self::Datetime(s) => format!("the datetime {s}"),
        }
    }
}

/// `"s"` if `n != 1`.
pub(crate) fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// A float as a user would write it (shortest round-trip form, always valid TOML when finite).
pub(crate) fn fmt_float(f: f64) -> String {
    if f.is_nan() {
        "nan".to_owned()
    } else if f.is_infinite() {
        if f > 0.0 { "inf" } else { "-inf" }.to_owned()
    } else {
        format!("{f:?}")
    }
}

/// A string as a TOML basic string, truncated if very long.
pub(crate) fn quote(s: &str) -> String {
    let shown: String = s.chars().take(60).collect();
    let mut out = String::from("\"");
    for c in shown.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    if shown.len() < s.len() {
        out.push('…');
    }
    out.push('"');
    out
}

/// A table entry: the key (with its own origin) and the value.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Entry {
    pub(crate) key: String,
    pub(crate) key_origin: Origin,
    pub(crate) value: Item,
}

/// A table, entries in the order they were parsed.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Table {
    pub(crate) entries: Vec<Entry>,
}

impl Table {
    /// The entry for `key`.
    pub(crate) fn get(&self, key: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.key == key)
    }

    /// The entry for `key`, mutably.
    pub(crate) fn get_mut(&mut self, key: &str) -> Option<&mut Entry> {
        self.entries.iter_mut().find(|e| e.key == key)
    }

    /// Set `key` to `value`, replacing an existing value (whose key origin is kept).
    pub(crate) fn set(&mut self, key: &str, value: Item) {
        if let Some(e) = self.get_mut(key) {
            e.value = value;
        } else {
            self.entries.push(Entry {
                key: key.to_owned(),
                key_origin: value.origin.clone(),
                value,
            });
        }
    }
}

/// Convert a parsed value; `origin` maps a span of the parsed text to an origin.
pub(crate) fn convert_value(
    v: &toml::Spanned<DeValue<'_>>,
    origin: &dyn Fn(Range<usize>) -> Origin,
) -> Item {
    let node = match v.get_ref() {
        DeValue::String(s) => Node::Str(s.to_string()),
        DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
            Ok(n) => Node::Int(n),
            Err(_) => Node::BigInt(i.to_string()),
        },
        DeValue::Float(f) => Node::Float(f.as_str().parse().unwrap_or(f64::NAN)),
        DeValue::Boolean(b) => Node::Bool(*b),
        DeValue::Datetime(d) => Node::Datetime(d.to_string()),
        DeValue::Array(a) => Node::Array(a.iter().map(|e| convert_value(e, origin)).collect()),
        DeValue::Table(t) => Node::Table(convert_table(t, origin)),
    };
    Item {
        node,
        origin: origin(v.span()),
    }
}

/// Convert a parsed table.
pub(crate) fn convert_table(t: &DeTable<'_>, origin: &dyn Fn(Range<usize>) -> Origin) -> Table {
    let mut entries: Vec<Entry> = t
        .iter()
        .map(|(k, v)| Entry {
            key: k.get_ref().to_string(),
            key_origin: origin(k.span()),
            value: convert_value(v, origin),
        })
        .collect();
    // The parser's map is sorted by key; report problems in source order instead.
    entries.sort_by_key(|e| e.key_origin.span().map_or(usize::MAX, |s| s.start));
    Table { entries }
}

/// Parse a whole document into a tree, or return the syntax error (message and span).
pub(crate) fn parse_document(text: &str) -> Result<Table, toml::de::Error> {
    let doc = DeTable::parse(text)?;
    Ok(convert_table(doc.get_ref(), &Origin::File))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_point_at_keys_and_values() {
        let text = "version = 1\n[run]\ndt = 0.5\n[[lattice]]\nphi = 0.25\n";
        let t = parse_document(text).unwrap();
        let run = t.get("run").unwrap();
        let Node::Table(run_t) = &run.value.node else {
            panic!()
        };
        let dt = run_t.get("dt").unwrap();
        assert_eq!(&text[dt.key_origin.span().unwrap()], "dt");
        assert_eq!(&text[dt.value.origin.span().unwrap()], "0.5");
        assert_eq!(dt.value.node, Node::Float(0.5));
        assert_eq!(t.entries[0].key, "version");
        let Node::Array(l) = &t.get("lattice").unwrap().value.node else {
            panic!()
        };
        assert_eq!(l.len(), 1);
    }

    #[test]
    fn big_integers_are_kept_not_lost() {
        let t = parse_document("a = 99999999999999999999\nb = 0x10\nc = -5\n").unwrap();
        assert!(matches!(t.get("a").unwrap().value.node, Node::BigInt(_)));
        assert_eq!(t.get("b").unwrap().value.node, Node::Int(16));
        assert_eq!(t.get("c").unwrap().value.node, Node::Int(-5));
    }
}
