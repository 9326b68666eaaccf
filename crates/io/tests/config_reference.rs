//! `docs/config.md` is the generated configuration reference and must be current.
//! Regenerate it with `UPDATE_DOCS=1 cargo test -p mesomix-io --test config_reference`.

use std::path::Path;

use mesomix_io::config::{load_str, reference_markdown};

#[test]
fn docs_config_md_is_current() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/config.md");
    let want = reference_markdown();
    if std::env::var("UPDATE_DOCS").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &want).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
        return;
    }
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        have == want,
        "{} is out of date; regenerate it with\n  UPDATE_DOCS=1 cargo test -p mesomix-io --test config_reference",
        path.display()
    );
}

#[test]
fn the_reference_lists_every_section_and_its_example_loads() {
    let md = reference_markdown();
    for needle in [
        "`[box]`",
        "`[fluid]`",
        "`[concentration]`",
        "`[kernel]`",
        "`[[lattice]]`",
        "`[run]`",
        "`[output]`",
        "| `smoothing_length` |",
        "| `histogram_bins` |",
        "`\"generic\"`, `\"paper\"`, `\"off\"`",
        "`[fluid.eos]`",
        "`run.integrator` (inline table in `[run]`)",
        "`[neighbour]`",
        "| `shear_viscosity` |",
        "| `bulk_viscosity` |",
        "| `background_pressure` |",
        "| `exponent` |",
        "| `velocity` |",
        "| `lambda` |",
        "| `skin` |",
        "| `sort_every` |",
        "| `eos` | table |",
        "| `integrator` | inline table |",
        "`\"linear\"`, `\"tait\"`",
        "`\"zero\"`, `\"thermal\"`",
        "in (0, 1]",
    ] {
        assert!(md.contains(needle), "missing {needle}");
    }
    let examples: Vec<&str> = md
        .split("```toml\n")
        .skip(1)
        .filter_map(|s| s.split("```").next())
        .collect();
    assert_eq!(examples.len(), 2, "a fixed and a flow example");
    for example in examples {
        let c = load_str(example, &[]).expect("the reference's examples must load");
        // The complete example is its own resolved form, up to the header comment and layout.
        assert_eq!(load_str(&c.resolved, &[]).unwrap().sim, c.sim);
    }
}
