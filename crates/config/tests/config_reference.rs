//! `docs/config.md` is the generated configuration reference and must be current.
//! Regenerate it with `UPDATE_DOCS=1 cargo test -p mesomix-config --test config_reference`.

use std::path::Path;

use mesomix_config::{load_str, reference_markdown};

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
        "{} is out of date; regenerate it with\n  UPDATE_DOCS=1 cargo test -p mesomix-config --test config_reference",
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
        "`[walls]`",
        "`[[event]]` (any number)",
        "`[[profile]]` (any number)",
        "`[[lattice]]` (at least one)",
        "| `kind` | string | `\"fluid\"` | `\"fluid\"`, `\"wall\"` |",
        "| `wall_plane` |",
        "| `wall_axis` |",
        "| `wall_velocity` |",
        "| `body_force` | array of 3 floats | `[0.0, 0.0, 0.0]` |",
        "| `beta_max_velocity` | float | `10.0` | >= 1 |",
        "| `repulsion_range` |",
        "| `repulsion_energy` |",
        "| `beta_max_phi` | float | `3.0` | >= 1 |",
        "| `guard` | string | `\"reflect\"` | `\"reflect\"`, `\"stop\"` |",
        "| `at_time` |",
        "| `at_step` |",
        "| `set` | inline table | **required** |",
        "| `axis` | string | **required** | `\"x\"`, `\"y\"`, `\"z\"` |",
        "| `bins` | integer | `32` | >= 1 |",
        "| `window` | float |",
        "`event.0.set.lattice.2.phi=0.6`",
        "`[smoothing]`",
        "| `variable` | boolean | `false` | `true`, `false` |",
        "| `h0` | float | `1.2` | > 0 |",
        "`[[interface]]` (any number)",
        "| `center` | float | **required** |",
        "| `widths` | array of 3 floats | `[3.0, 3.0, 3.0]` | each > 0 |",
        "| `fine_side` | string | **required** | `\"below\"`, `\"above\"` |",
        "| `fine_mass` | float | **required** | > 0 |",
        "| `split` | integer | `2` | in [2, 64] |",
        "`smoothing.variable = true` needs `run.motion = \"moving\"`",
    ] {
        assert!(md.contains(needle), "missing {needle}");
    }
    let examples: Vec<&str> = md
        .split("```toml\n")
        .skip(1)
        .filter_map(|s| s.split("```").next())
        .collect();
    assert_eq!(
        examples.len(),
        4,
        "a fixed, a flow, a wall and a multiscale example"
    );
    let multiscale = load_str(examples[3], &[]).expect("the multiscale example loads");
    assert_eq!(multiscale.sim.interfaces.len(), 2);
    assert!(multiscale.sim.smoothing.variable);
    for example in examples {
        let c = load_str(example, &[]).expect("the reference's examples must load");
        // The complete example is its own resolved form, up to the header comment and layout.
        assert_eq!(load_str(&c.resolved, &[]).unwrap().sim, c.sim);
    }
}
