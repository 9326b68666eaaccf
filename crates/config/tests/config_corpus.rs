//! The input corpus: every file in `inputs/good/` loads; every `inputs/bad/NAME.toml` fails with
//! a rendered error containing each line of `NAME.expected` (with the overrides listed one per
//! line in `NAME.args`, if present).

use std::path::{Path, PathBuf};

use mesomix_config::{ConfigError, load_file, load_str, parse_overrides};

fn inputs(dir: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/inputs")
        .join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn name(p: &Path) -> String {
    p.file_name().unwrap().to_string_lossy().into_owned()
}

#[test]
fn good_inputs_load() {
    let files = inputs("good");
    assert!(files.len() >= 5);
    for f in files {
        if let Err(e) = load_file(&f, &[]) {
            let text = std::fs::read_to_string(&f).unwrap();
            panic!("{} should load:\n{}", name(&f), e.render(&name(&f), &text));
        }
    }
}

/// Render what a user would see for this bad input.
fn rendered_error(path: &Path) -> Result<String, String> {
    let text = std::fs::read_to_string(path).unwrap();
    let args: Vec<String> = std::fs::read_to_string(path.with_extension("args"))
        .map(|a| {
            a.lines()
                .filter(|l| !l.trim().is_empty())
                .map(str::to_owned)
                .collect()
        })
        .unwrap_or_default();
    let render = |e: ConfigError, source: &str, text: &str| {
        let mut s = e.render(source, text);
        s.push_str("\n--- Display ---\n");
        s.push_str(&e.to_string());
        s
    };
    let overrides = match parse_overrides(&args) {
        Ok(o) => o,
        Err(e) => return Ok(render(e, "command line", "")),
    };
    match load_str(&text, &overrides) {
        Ok(_) => Err(format!("{} loaded but should fail", name(path))),
        Err(e) => {
            assert!(!e.problems.is_empty());
            Ok(render(e, &name(path), &text))
        }
    }
}

#[test]
fn bad_inputs_fail_with_the_expected_message() {
    let files = inputs("bad");
    assert!(files.len() >= 25, "only {} bad inputs", files.len());
    let mut failures = Vec::new();
    for f in &files {
        let expected = std::fs::read_to_string(f.with_extension("expected"))
            .unwrap_or_else(|_| panic!("{} has no .expected file", name(f)));
        match rendered_error(f) {
            Err(msg) => failures.push(msg),
            Ok(out) => {
                for want in expected.lines().filter(|l| !l.trim().is_empty()) {
                    if !out.contains(want) {
                        failures.push(format!("{}: missing `{want}` in\n{out}", name(f)));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn every_bad_input_has_an_expectation_and_vice_versa() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/inputs/bad");
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension()
            .is_some_and(|x| x == "expected" || x == "args")
        {
            assert!(
                p.with_extension("toml").exists(),
                "{} has no .toml",
                name(&p)
            );
        }
    }
}
