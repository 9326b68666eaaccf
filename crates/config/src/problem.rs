//! Problems found while loading a configuration, and their rustc-like rendering.

use std::fmt;
use std::ops::Range;

/// One thing wrong with a configuration: a syntax error, a missing or unknown key, a value of the
/// wrong type or out of range, or an inconsistency between keys.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Dotted path of the offending key, e.g. `run.dt` or `lattice.0.phi` (array elements and
    /// array-of-table entries are numbered from 0).
    pub key: String,
    /// What is wrong.
    pub message: String,
    /// How to fix it, where there is something useful to say.
    pub help: Option<String>,
    /// Byte range in the source text; `None` if the value came from an override or is missing.
    pub span: Option<Range<usize>>,
    /// 1-based line and column (in characters) of the start of `span`.
    pub line_col: Option<(usize, usize)>,
}

impl Problem {
    /// A problem without location or help.
    pub(crate) fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
            help: None,
            span: None,
            line_col: None,
        }
    }

    /// Attach a help text.
    pub(crate) fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }

    /// Attach a help text if there is one.
    pub(crate) fn with_help_opt(mut self, help: Option<String>) -> Self {
        self.help = help;
        self
    }

    /// Attach a source span.
    pub(crate) fn with_span(mut self, span: Option<Range<usize>>) -> Self {
        self.span = span;
        self
    }

    /// Render like rustc: the message, `--> file:line:col`, the source line, a caret under the
    /// span and the help.
    ///
    /// `text` should be the text the span refers to; a span that does not fit `text` is
    /// rendered without the source excerpt (never a panic).
    pub fn render(&self, source_name: &str, text: &str) -> String {
        let mut out = format!("error: {}: {}\n", self.key, self.message);
        let excerpt = self.span.as_ref().and_then(|s| excerpt(text, s));
        match (
            &excerpt,
            self.line_col
                .or_else(|| self.span.as_ref().and_then(|s| line_col(text, s.start))),
        ) {
            (Some(ex), _) => {
                let num = ex.line.to_string();
                let pad = " ".repeat(num.len());
                out.push_str(&format!("{pad}--> {source_name}:{}:{}\n", ex.line, ex.col));
                out.push_str(&format!("{pad} |\n"));
                out.push_str(&format!("{num} | {}\n", ex.source_line));
                out.push_str(&format!("{pad} | {}{}\n", ex.prefix, "^".repeat(ex.carets)));
                if let Some(help) = &self.help {
                    out.push_str(&format!("{pad} = help: {help}\n"));
                }
            }
            (None, Some((line, col))) => {
                out.push_str(&format!("  --> {source_name}:{line}:{col}\n"));
                if let Some(help) = &self.help {
                    out.push_str(&format!("  = help: {help}\n"));
                }
            }
            (None, None) => {
                out.push_str(&format!("  --> {source_name}\n"));
                if let Some(help) = &self.help {
                    out.push_str(&format!("  = help: {help}\n"));
                }
            }
        }
        out
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "error: {}: {}", self.key, self.message)?;
        if let Some((line, col)) = self.line_col {
            write!(f, "\n  --> {line}:{col}")?;
        }
        if let Some(help) = &self.help {
            write!(f, "\n  help: {help}")?;
        }
        Ok(())
    }
}

/// Every problem found in a configuration (never empty when returned as an error).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct ConfigError {
    /// The problems, in source order where they have a location, then the others.
    pub problems: Vec<Problem>,
}

impl ConfigError {
    /// Render every problem like rustc (see [`Problem::render`]), separated by blank lines.
    pub fn render(&self, source_name: &str, text: &str) -> String {
        let mut out = String::new();
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                out.push('\n');
            }
            out.push_str(&p.render(source_name, text));
        }
        let n = self.problems.len();
        out.push_str(&format!(
            "\nerror: {source_name}: {n} problem{} in the configuration\n",
            if n == 1 { "" } else { "s" }
        ));
        out
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

/// 1-based line and column (counted in characters) of byte offset `pos` in `text`, or `None` if
/// `pos` is past the end or not on a character boundary.
pub(crate) fn line_col(text: &str, pos: usize) -> Option<(usize, usize)> {
    let before = text.get(..pos)?;
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = before.get(line_start..)?.chars().count() + 1;
    Some((line, col))
}

/// The source line under a span, prepared for display.
struct Excerpt {
    line: usize,
    col: usize,
    source_line: String,
    /// Whitespace up to the span start (tabs preserved so the caret lines up).
    prefix: String,
    carets: usize,
}

fn excerpt(text: &str, span: &Range<usize>) -> Option<Excerpt> {
    let start = span.start.min(text.len());
    if !text.is_char_boundary(start) {
        return None;
    }
    let (line, col) = line_col(text, start)?;
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let raw_line = &text[line_start..line_end];
    let source_line = raw_line.trim_end_matches('\r').to_owned();
    let prefix: String = text[line_start..start]
        .chars()
        .map(|c| if c == '\t' { '\t' } else { ' ' })
        .collect();
    let end = span.end.clamp(start, line_end);
    let carets = text
        .get(start..end)
        .map_or(1, |s| s.trim_end_matches('\r').chars().count())
        .max(1);
    Some(Excerpt {
        line,
        col,
        source_line,
        prefix,
        carets,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        let t = "a = 1\nbb = 2\n";
        assert_eq!(line_col(t, 0), Some((1, 1)));
        assert_eq!(line_col(t, 6), Some((2, 1)));
        assert_eq!(line_col(t, 11), Some((2, 6)));
        assert_eq!(line_col(t, 100), None);
    }

    #[test]
    fn render_puts_caret_under_span() {
        let t = "[run]\ndt = -0.01\n";
        let mut p = Problem::new("run.dt", "must be > 0, found -0.01")
            .with_help("the time step")
            .with_span(Some(11..16));
        p.line_col = line_col(t, 11);
        let r = p.render("x.toml", t);
        assert!(r.contains("--> x.toml:2:6"), "{r}");
        assert!(r.contains("2 | dt = -0.01\n  |      ^^^^^\n"), "{r}");
        assert!(r.contains("= help: the time step"), "{r}");
    }

    #[test]
    fn render_never_panics_on_foreign_spans() {
        let t = "é = 1";
        #[allow(clippy::reversed_empty_ranges)]
        let spans = [0..1, 1..2, 3..100, 100..200, 4..2];
        for span in spans {
            let p = Problem::new("k", "m").with_span(Some(span));
            let _ = p.render("f", t);
        }
    }

    #[test]
    fn display_matches_the_block_format() {
        let mut p = Problem::new("run.dt", "bad").with_help("fix it");
        p.line_col = Some((3, 4));
        assert_eq!(
            p.to_string(),
            "error: run.dt: bad\n  --> 3:4\n  help: fix it"
        );
    }
}
