"""The Python module against the CLI and against itself (pytest; `.ci/run` runs it after
`pip install ./crates/python numpy pytest`).

The CLI binary is target/release/mesomix (or $MESOMIX_BIN): the hash tests fail with that
path in the message when it is missing, never skip.
"""

import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import mesomix

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples"
BIN = Path(os.environ.get("MESOMIX_BIN", ROOT / "target" / "release" / "mesomix"))

# Short versions of the examples: (file, overrides).
CASES = {
    "fixed": ("fixed_lattice.toml", {"run.equilibration_steps": 20, "run.steps": 60}),
    "moving": ("flow_case2.toml", {"run.equilibration_steps": 10, "run.steps": 30}),
    "walls": ("diffusion_walls.toml", {"run.equilibration_steps": 10, "run.steps": 30,
                                       "event.0.at_time": 1.0, "run.sample_every": 5}),
    "multiscale": ("multiscale_sec5.toml", {"run.equilibration_steps": 20, "run.steps": 40}),
}


def cli_summary(tmp_path, name, threads):
    """summary.json of `mesomix run` on a case."""
    assert BIN.exists(), f"the CLI binary {BIN} is missing: cargo build --release (or set MESOMIX_BIN)"
    file, overrides = CASES[name]
    out = tmp_path / f"cli-{name}-{threads}"
    args = [str(BIN), "run", str(EXAMPLES / file), "--out", str(out), "-q", "--threads", str(threads)]
    for k, v in overrides.items():
        args += ["--set", f"{k}={v}"]
    subprocess.run(args, check=True, capture_output=True)
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_trajectory_is_the_clis_on_any_thread_count(tmp_path, name):
    file, overrides = CASES[name]
    cli = cli_summary(tmp_path, name, threads=1)
    for threads in (1, 2):
        sim = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=threads)
        assert sim.run() == cli["steps"] + cli["equilibration_steps"]
        summary = sim.finish()
        assert sim.trajectory_hash == cli["trajectory_hash"], (name, threads)
        assert summary["trajectory_hash"] == cli["trajectory_hash"]
        # The statistics too (every key but the timing ones and the thread count).
        loose = {"wall_seconds", "particle_steps_per_second", "pair_updates_per_second", "threads"}
        assert {k: v for k, v in summary.items() if k not in loose} == \
            {k: v for k, v in cli.items() if k not in loose}, (name, threads)


def test_arrays_have_their_shapes_dtypes_and_the_summarys_values():
    file, overrides = CASES["walls"]
    sim = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    sim.run()
    summary = sim.finish()
    n = len(sim)
    assert summary["particles"] == n
    for name, shape, dtype in [("positions", (n, 3), np.float64), ("velocities", (n, 3), np.float64),
                               ("phi", (n,), np.float64), ("mass", (n,), np.float64),
                               ("h", (n,), np.float64), ("density", (n,), np.float64),
                               ("tags", (n,), np.uint64), ("kind", (n,), np.uint8)]:
        a = getattr(sim, name)
        assert a.shape == shape and a.dtype == dtype, name
        assert a.flags.writeable, name
    tags = sim.tags
    assert np.all(np.diff(tags.astype(np.int64)) > 0), "tag order"
    fluid = sim.kind == mesomix.Simulation.KIND_FLUID
    assert 0 < fluid.sum() < n, "the walled channel has fluid and walls"
    m, phi, v = sim.mass[fluid], sim.phi[fluid], sim.velocities[fluid]
    # The summary's totals are exact sums: the float sums agree to round-off.
    solute = (m * phi).sum()
    assert abs(solute - summary["solute_final"]) <= 1e-12 * abs(solute), (solute, summary["solute_final"])
    assert abs(m.sum() - summary["mass_final"]) <= 1e-12 * m.sum()
    p = (m[:, None] * v).sum(axis=0)
    scale = (m * np.linalg.norm(v, axis=1)).sum()
    assert np.all(np.abs(p - np.array(summary["momentum_final"])) <= 1e-12 * scale)


def test_a_copy_is_a_copy_and_setting_phi_and_velocities_is_validated():
    file, overrides = CASES["fixed"]
    sim = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    phi = sim.phi
    phi[:] = 0.0
    assert np.all(sim.phi != 0.0), "the arrays are copies"
    new = np.full(len(sim), 0.25)
    sim.set_phi(new)
    assert np.all(sim.phi == 0.25)
    bad = new.copy()
    bad[7] = 1.5
    with pytest.raises(ValueError, match="value 7"):
        sim.set_phi(bad)
    assert np.all(sim.phi == 0.25), "nothing changes on an error"
    with pytest.raises(ValueError, match="shape"):
        sim.set_phi(new[:-1])
    v = np.zeros((len(sim), 3))
    v[3, 1] = np.nan
    with pytest.raises(ValueError, match="value 3"):
        sim.set_velocities(v)
    sim.run(10)
    assert sim.steps_done == 10


def test_a_restart_continues_bit_for_bit(tmp_path):
    file, overrides = CASES["moving"]
    whole = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=2)
    whole.run()
    reference = whole.finish()
    first = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    first.run(17)
    ckpt = tmp_path / "at17.mmx"
    first.save_checkpoint(ckpt)
    second = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=2, restart=ckpt)
    assert second.steps_done == 17
    second.run()
    summary = second.finish()
    assert summary["trajectory_hash"] == reference["trajectory_hash"]
    for k in ("groups", "kinetic_temperature", "pressure_mean", "samples", "solute_final"):
        assert summary.get(k) == reference.get(k), k


def test_configuration_errors_carry_every_problem_with_its_key():
    text = (EXAMPLES / "fixed_lattice.toml").read_text()
    with pytest.raises(mesomix.ConfigError) as e:
        mesomix.Simulation.from_toml(text, set={"run.dt": -1.0, "lattice.0.phi": 2.0})
    keys = [p["key"] for p in e.value.problems]
    assert "run.dt" in keys and "lattice.0.phi" in keys, keys
    assert "run.dt" in str(e.value)
    with pytest.raises(mesomix.ConfigError) as e:
        mesomix.check(toml="[run]\nstepz = 3\n")
    assert any("stepz" in p["key"] or "stepz" in p["message"] for p in e.value.problems)
    with pytest.raises(mesomix.ConfigError, match="cannot read"):
        mesomix.Simulation.from_file("/no/such/file.toml")
    assert isinstance(e.value, ValueError)


def test_a_dict_configuration_is_the_files():
    import tomllib
    file, overrides = CASES["fixed"]
    d = tomllib.loads((EXAMPLES / file).read_text())
    a = mesomix.Simulation.from_dict(d, set=overrides, threads=1)
    b = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    a.run(30)
    b.run(30)
    assert a.trajectory_hash == b.trajectory_hash


def test_the_callback_sees_the_state_and_can_stop_the_run():
    file, overrides = CASES["fixed"]
    sim = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    seen = []

    def look(s):
        seen.append((s.steps_done, float(s.phi.mean())))
        return s.steps_done < 30

    taken = sim.run(callback=look, every=10)
    assert [k for k, _ in seen] == [10, 20, 30]
    assert taken == 30 and sim.steps_done == 30
    assert sim.run() == sim.total_steps - 30  # the run goes on


def test_ctrl_c_stops_at_a_step_boundary_with_the_state_intact():
    file, _ = CASES["moving"]
    overrides = {"run.equilibration_steps": 0, "run.steps": 100000}
    sim = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    # Python's own Ctrl-C handler, whatever the test runner inherited: a shell starts background
    # jobs (`.ci/run &`) with SIGINT ignored, and Python then installs no handler, so the signal
    # below would be dropped and the run go on to its end (seen: a 5-minute run, "DID NOT RAISE").
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.0, lambda: signal.raise_signal(signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            sim.run()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert time.monotonic() - t0 < 5.0, "Ctrl-C is seen within a chunk"
    done = sim.steps_done
    assert 0 < done < 100000
    h = sim.trajectory_hash
    # The same steps in a fresh simulation give the same state: nothing was half done.
    again = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    again.run(done)
    assert again.trajectory_hash == h
    sim.run(5)  # and it goes on
    assert sim.steps_done == done + 5


def test_the_outputs_in_a_directory_are_the_clis(tmp_path):
    file, overrides = CASES["walls"]
    cli = cli_summary(tmp_path, "walls", threads=1)
    summary = mesomix.run(EXAMPLES / file, tmp_path / "py", set=overrides, threads=1)
    assert summary["trajectory_hash"] == cli["trajectory_hash"]
    assert summary["trajectory_hash"] == cli["trajectory_hash"]
    cli_dir, py_dir = tmp_path / "cli-walls-1", tmp_path / "py"
    # Every file of the CLI but its log of messages (log.txt), byte for byte but the summary's
    # timing keys and the checkpoint's (its runner state holds the wall-clock seconds).
    cli_files = sorted(str(p.relative_to(cli_dir)) for p in cli_dir.rglob("*") if p.is_file())
    py_files = sorted(str(p.relative_to(py_dir)) for p in py_dir.rglob("*") if p.is_file())
    assert py_files == [f for f in cli_files if f != "log.txt"]
    for name in py_files:
        if name not in ("summary.json", "checkpoint.mmx"):
            assert (py_dir / name).read_bytes() == (cli_dir / name).read_bytes(), name
    # The checkpoint continues into the same state from either.
    a = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, restart=py_dir / "checkpoint.mmx")
    b = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, restart=cli_dir / "checkpoint.mmx")
    assert a.trajectory_hash == b.trajectory_hash == cli["trajectory_hash"]


def test_an_earlier_runs_outputs_are_kept_unless_overwrite(tmp_path):
    file, overrides = CASES["fixed"]
    first = mesomix.run(EXAMPLES / file, tmp_path / "out", set=overrides, threads=1)
    before = (tmp_path / "out" / "summary.json").read_bytes()
    with pytest.raises(mesomix.RunError, match="summary.json"):
        mesomix.run(EXAMPLES / file, tmp_path / "out", set=overrides, threads=1)
    assert (tmp_path / "out" / "summary.json").read_bytes() == before, "nothing was written"
    again = mesomix.run(EXAMPLES / file, tmp_path / "out", set=overrides, threads=1, overwrite=True)
    assert again["trajectory_hash"] == first["trajectory_hash"]


def test_a_run_too_big_for_the_machine_is_refused_before_it_allocates():
    file, _ = CASES["fixed"]
    n = 900  # 7.3e8 particles: hundreds of GiB (under the 1e9 the configuration allows)
    side = 3.125 * n
    with pytest.raises(mesomix.RunError, match="memory"):
        mesomix.Simulation.from_file(EXAMPLES / file, set={
            "box.lengths": [side] * 3, "lattice.0.hi": [side] * 3, "lattice.0.cells": [n] * 3})


def test_a_time_step_above_its_stability_rules_warns_before_the_run():
    file, overrides = CASES["moving"]
    with pytest.warns(UserWarning, match="acoustic time-step limit 0.3"):
        mesomix.Simulation.from_file(EXAMPLES / file, set={**overrides, "run.dt": 1.0}, threads=1)


def test_profiles_and_thermo_are_arrays():
    file, overrides = CASES["walls"]
    sim = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    sim.run()
    sim.finish()
    th = sim.thermo
    assert th["step"].dtype == np.int64 and th["temperature_xyz"].shape == (len(th["step"]), 3)
    profs = sim.profiles
    assert profs, "the walled channel has a profile"
    w = profs[0]["windows"][0]
    assert w["phi"].shape == w["x"].shape and w["samples"] > 0


def test_a_run_cannot_go_past_its_plan():
    file, overrides = CASES["fixed"]
    sim = mesomix.Simulation.from_file(EXAMPLES / file, set=overrides, threads=1)
    with pytest.raises(ValueError, match="remain in the plan"):
        sim.run(sim.total_steps + 1)
    with pytest.raises(mesomix.RunError, match="advance the remaining"):
        sim.finish()
