//! `load_str` and `parse_overrides` never panic, whatever they are given.

use mesomix_config::{load_str, parse_overrides};
use proptest::prelude::*;

const VALID: &str = include_str!("inputs/good/paper_case1_m25.toml");
/// Walls, events and profiles.
const WALLS: &str = include_str!("inputs/good/walls_sec6.toml");
/// Two resolutions: variable smoothing length and two interfaces.
const MULTISCALE: &str = include_str!("inputs/good/sec5_multiscale.toml");

/// Fragments that make mutations likely to reach the validator rather than the parser.
const FRAGMENTS: &[&str] = &[
    "=",
    "[",
    "]",
    "[[",
    "]]",
    "\"",
    "'",
    ",",
    ".",
    "\n",
    "#",
    "{",
    "}",
    "-",
    "0",
    "1e308",
    "-1",
    "nan",
    "inf",
    "true",
    "1979-05-27",
    "99999999999999999999",
    "lattice",
    "[[lattice]]",
    "[run]",
    "phi = 2",
    "dt = 0",
    "cells = [0, 0, 0]",
    "é",
    "\t",
    "0x10",
    "1_0",
    "kind = \"wall\"",
    "[[event]]",
    "[[profile]]",
    "set = {",
    "\"lattice.0.phi\"",
    "wall_plane = 7",
    "at_step = 1",
    "[smoothing]",
    "variable = true",
    "[[interface]]",
    "fine_side = \"above\"",
    "split = 3",
];

fn mutate(text: &str, ops: &[(u8, usize, usize)]) -> String {
    let mut s: Vec<char> = text.chars().collect();
    for &(op, pos, arg) in ops {
        let pos = if s.is_empty() { 0 } else { pos % (s.len() + 1) };
        match op % 4 {
            0 => {
                let end = (pos + arg % 8).min(s.len());
                s.drain(pos..end);
            }
            1 => {
                let frag = FRAGMENTS[arg % FRAGMENTS.len()];
                for (i, c) in frag.chars().enumerate() {
                    s.insert(pos + i, c);
                }
            }
            2 => {
                if pos < s.len() {
                    s[pos] = char::from_u32(arg as u32 % 0x80).unwrap_or('x');
                }
            }
            _ => {
                // Duplicate a line-ish chunk.
                let end = (pos + arg % 40).min(s.len());
                let chunk: Vec<char> = s[pos..end].to_vec();
                for (i, c) in chunk.into_iter().enumerate() {
                    s.insert(pos + i, c);
                }
            }
        }
    }
    s.into_iter().collect()
}

/// Cases per property: 2000, or `MESOMIX_FUZZ_CASES` for a long fuzzing session, e.g.
/// `MESOMIX_FUZZ_CASES=200000 cargo test --release -p mesomix-config --test config_fuzz`.
fn cases() -> u32 {
    std::env::var("MESOMIX_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn random_strings_never_panic(text in "\\PC{0,300}") {
        let _ = load_str(&text, &[]);
    }

    #[test]
    fn random_tomlish_strings_never_panic(text in "([a-z_\\[\\]=.,\" 0-9\\-{}\n]){0,200}") {
        let _ = load_str(&text, &[]);
    }

    #[test]
    fn mutations_of_a_valid_file_never_panic(
        ops in prop::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..8)
    ) {
        let text = mutate(VALID, &ops);
        if let Err(e) = load_str(&text, &[]) {
            prop_assert!(!e.problems.is_empty());
            // Every failure names a concrete problem (no silent "could not be validated").
            prop_assert!(e.problems.iter().all(|p| p.key != "(config)"), "{}", e);
            let _ = e.render("fuzz.toml", &text);
            let _ = e.to_string();
        }
    }

    #[test]
    fn random_overrides_never_panic(
        args in prop::collection::vec("[a-z_.0-9]{0,20}(=[\\PC]{0,20})?", 0..5)
    ) {
        if let Err(e) = parse_overrides(&args).and_then(|o| load_str(VALID, &o)) {
            let _ = e.render("fuzz.toml", VALID);
        }
    }

    #[test]
    fn known_keys_with_random_values_never_panic(
        key in prop::sample::select(vec![
            "version", "box", "box.lengths", "box.lengths.1", "box.periodic", "fluid.temperature",
            "concentration.scheme", "concentration.max_substep_depth", "kernel.kind", "lattice",
            "lattice.0", "lattice.0.cells", "lattice.0.cells.2", "lattice.1.phi", "lattice.1",
            "lattice.0.smoothing_length", "run.dt", "run.steps", "run.seed", "output.histogram_bins",
            "run.motion", "fluid.shear_viscosity", "fluid.bulk_viscosity", "fluid.eos",
            "fluid.eos.kind", "fluid.eos.exponent", "fluid.eos.background_pressure",
            "fluid.eos.sound_speed", "lattice.0.velocity", "run.integrator",
            "run.integrator.kind", "run.integrator.lambda", "neighbour", "neighbour.skin",
            "neighbour.sort_every", "lattice.0.kind", "lattice.0.wall_axis",
            "lattice.0.wall_plane", "lattice.0.wall_velocity", "fluid.body_force", "walls",
            "walls.beta_max_phi", "walls.guard", "event", "event.0", "event.0.at_time",
            "event.0.at_step", "event.0.set", "event.0.set.lattice.0.phi", "profile",
            "profile.0", "profile.0.axis", "profile.0.bins", "profile.0.window",
            "smoothing", "smoothing.variable", "smoothing.h0", "interface", "interface.0",
            "interface.0.axis", "interface.0.center", "interface.0.widths",
            "interface.0.widths.1", "interface.0.fine_side", "interface.0.fine_mass",
            "interface.0.split",
        ]),
        value in prop::sample::select(vec![
            "0", "-1", "1e308", "-1e308", "nan", "inf", "0.5", "true", "[]", "[1, 2, 3]",
            "[0, 0, 0]", "[1e308, 1, 1]", "{}", "{phi = 0.5}", "x", "\"lucy\"", "[[1]]",
            "9223372036854775807", "99999999999999999999", "1979-05-27", "moving", "thermal",
            "tait", "{kind = \"tait\"}", "{lambda = 0.65}", "{lamda = 1}", "1e-300",
            "wall", "z", "reflect", "{ \"lattice.0.phi\" = 0.5 }", "{at_step = 3, set = {}}",
            "{axis = \"y\"}", "false", "below", "above", "1.2", "25", "12.5",
            "{axis = \"z\", center = 12.5, fine_side = \"below\", fine_mass = 25}",
        ]),
    ) {
        let args = vec![format!("{key}={value}")];
        if let Ok(o) = parse_overrides(&args) {
            match load_str(VALID, &o) {
                Ok(c) => {
                    // Whatever loads must reload from its resolved text to the same spec.
                    let again = load_str(&c.resolved, &[]).expect("resolved text must load");
                    prop_assert_eq!(again.sim, c.sim);
                }
                Err(e) => {
                    prop_assert!(e.problems.iter().all(|p| p.key != "(config)"), "{}", e);
                    let _ = e.render("fuzz.toml", VALID);
                }
            }
        }
    }

    #[test]
    fn mutations_of_a_wall_file_never_panic(
        ops in prop::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..8)
    ) {
        let text = mutate(WALLS, &ops);
        match load_str(&text, &[]) {
            Ok(c) => {
                let again = load_str(&c.resolved, &[]).expect("resolved text must load");
                prop_assert_eq!(again.sim, c.sim);
                prop_assert_eq!(again.output, c.output);
            }
            Err(e) => {
                prop_assert!(e.problems.iter().all(|p| p.key != "(config)"), "{}", e);
                let _ = e.render("fuzz.toml", &text);
            }
        }
    }

    #[test]
    fn wall_keys_with_random_values_never_panic(
        pairs in prop::collection::vec((
            prop::sample::select(vec![
                "lattice.0.kind", "lattice.1.kind", "lattice.3.kind", "lattice.0.wall_axis",
                "lattice.3.wall_plane", "lattice.0.wall_velocity", "lattice.1.wall_plane",
                "fluid.body_force", "walls.beta_max_velocity", "walls.guard", "event.0.at_time",
                "event.0.at_step", "event.0.set", "event.1", "event.0.set.lattice.3.phi",
                "event.0.set.fluid.body_force", "event.0.set.lattice.7.wall_velocity",
                "profile.0.window", "profile.2", "profile.1.bins", "box.periodic", "run.motion",
                "run.steps", "lattice.0.hi", "lattice.3.lo",
            ]),
            prop::sample::select(vec![
                "0", "-1", "1e308", "nan", "inf", "0.5", "1", "100", "true", "[]", "[0, 0, 0]",
                "[1, 0, 0]", "[0, 0, 1]", "[1, 2]", "{}", "wall", "fluid", "x", "z", "stop",
                "moving", "[true, true, true]", "[false, true, false]", "[50, 50, 20]",
                "[0, 0, 200]", "{ \"lattice.0.phi\" = 0.5 }", "{ \"lattice.3.phi\" = 2 }",
                "{ fluid.body_force = [1, 0, 0] }", "{ run.dt = 1 }",
                "{at_step = 3, set = { \"lattice.3.phi\" = 0.1 }}", "{axis = \"y\"}",
                "99999999999999999999",
            ]),
        ), 1..4),
    ) {
        let args: Vec<String> = pairs.iter().map(|(k, v)| format!("{k}={v}")).collect();
        if let Ok(o) = parse_overrides(&args) {
            match load_str(WALLS, &o) {
                Ok(c) => {
                    let again = load_str(&c.resolved, &[]).expect("resolved text must load");
                    prop_assert_eq!(again.sim, c.sim);
                    prop_assert_eq!(again.output, c.output);
                }
                Err(e) => {
                    prop_assert!(e.problems.iter().all(|p| p.key != "(config)"), "{}", e);
                    let _ = e.render("fuzz.toml", WALLS);
                }
            }
        }
    }

    #[test]
    fn mutations_of_a_multiscale_file_never_panic(
        ops in prop::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..8)
    ) {
        let text = mutate(MULTISCALE, &ops);
        match load_str(&text, &[]) {
            Ok(c) => {
                let again = load_str(&c.resolved, &[]).expect("resolved text must load");
                prop_assert_eq!(again.sim, c.sim);
                prop_assert_eq!(again.output, c.output);
            }
            Err(e) => {
                prop_assert!(e.problems.iter().all(|p| p.key != "(config)"), "{}", e);
                let _ = e.render("fuzz.toml", &text);
            }
        }
    }

    #[test]
    fn multiscale_keys_with_random_values_never_panic(
        pairs in prop::collection::vec((
            prop::sample::select(vec![
                "smoothing", "smoothing.variable", "smoothing.h0", "interface", "interface.0",
                "interface.1", "interface.2", "interface.0.axis", "interface.1.center",
                "interface.0.center", "interface.0.widths", "interface.1.widths.0",
                "interface.0.fine_side", "interface.1.fine_mass", "interface.0.split",
                "interface.1.split", "lattice.1.mass", "lattice.0.alternate_mass",
                "lattice.0.kind", "run.motion", "box.periodic", "box.lengths.2",
            ]),
            prop::sample::select(vec![
                "0", "-1", "1e308", "nan", "inf", "0.5", "1", "2", "3", "64", "65", "4.5",
                "54.5", "95.5", "100", "200", "300", "true", "false", "\"true\"", "[]",
                "[3, 3, 3]", "[0, 3, 3]", "[1e308, 1e308, 1e308]", "[1, 2]", "{}", "x", "z",
                "below", "above", "left", "fixed", "moving", "wall", "[true, true, false]",
                "{axis = \"z\", center = 30, fine_side = \"above\", fine_mass = 100}",
                "{axis = \"x\", center = 25, fine_side = \"below\", fine_mass = 100, split = 2}",
                "{variable = false}", "99999999999999999999",
            ]),
        ), 1..4),
    ) {
        let args: Vec<String> = pairs.iter().map(|(k, v)| format!("{k}={v}")).collect();
        if let Ok(o) = parse_overrides(&args) {
            match load_str(MULTISCALE, &o) {
                Ok(c) => {
                    let again = load_str(&c.resolved, &[]).expect("resolved text must load");
                    prop_assert_eq!(again.sim, c.sim);
                    prop_assert_eq!(again.output, c.output);
                }
                Err(e) => {
                    prop_assert!(e.problems.iter().all(|p| p.key != "(config)"), "{}", e);
                    let _ = e.render("fuzz.toml", MULTISCALE);
                }
            }
        }
    }
}
