"""mesomix from Python: fluctuating hydrodynamics of binary mixtures with multiscale SDPD.

The runs of the ``mesomix`` command line, with the state as numpy arrays::

    import mesomix
    sim = mesomix.Simulation.from_file("examples/fixed_case1.toml", set={"run.steps": 2000})
    sim.run()                       # the GIL is released while stepping; Ctrl-C stops between steps
    phi = sim.phi                   # numpy array, tag order (a copy)
    summary = sim.finish()          # the dict of summary.json
    assert summary["trajectory_hash"] == sim.trajectory_hash

A configuration gives the same trajectory, bit for bit, as ``mesomix run`` on any thread count.
See docs/python.md for the whole API.
"""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _mesomix
from ._mesomix import ConfigError, RunError

__all__ = [
    "ConfigError",
    "RunError",
    "Simulation",
    "check",
    "run",
    "validate",
    "__version__",
]

__version__: str = _mesomix.__version__

PathLike = Union[str, "os.PathLike[str]"]
Overrides = Union[None, Mapping[str, Any], Sequence[str]]

#: Seconds of stepping between two looks at Ctrl-C and the callback (the GIL is held only then).
CHUNK_SECONDS = 0.05


def _overrides(set: Overrides) -> List[str]:
    """``--set`` arguments from a dict ``{"run.steps": 100}`` or a list of ``"KEY=VALUE"``."""
    if set is None:
        return []
    if isinstance(set, Mapping):
        return [f"{k}={_mesomix.override_value(v, k)}" for k, v in set.items()]
    if isinstance(set, str):
        return [set]
    return [str(s) for s in set]


def _source(config: Union[PathLike, Mapping[str, Any]], toml: Optional[str]):
    """(TOML text, name in messages) of a path, a dict or a TOML string."""
    if toml is not None:
        return toml, "<string>"
    if isinstance(config, Mapping):
        return _mesomix.dict_to_toml(dict(config)), "<dict>"
    path = os.fspath(config)
    try:
        with open(path, encoding="utf-8") as f:
            return f.read(), path
    except OSError as e:
        raise ConfigError(f"error: {path}: cannot read the configuration file: {e}") from None


def check(config: Union[PathLike, Mapping[str, Any], None] = None, *, toml: Optional[str] = None,
          set: Overrides = None) -> Dict[str, Any]:
    """Validate a configuration as ``mesomix check`` does, without running it.

    Returns ``{"particles", "equilibration_steps", "steps", "dt"}``; raises :class:`ConfigError`
    listing every problem with its key (the messages of ``mesomix check``).
    """
    text, source = _source(config, toml)
    n, eq, steps, dt = _mesomix.check(text, source, _overrides(set))
    return {"particles": n, "equilibration_steps": eq, "steps": steps, "dt": dt}


def run(config: Union[PathLike, Mapping[str, Any], None] = None, out: PathLike = "out", *,
        toml: Optional[str] = None, set: Overrides = None, threads: int = 0,
        restart: Optional[PathLike] = None, overwrite: bool = False,
        force: bool = False) -> Dict[str, Any]:
    """Run a configuration into ``out`` as ``mesomix run CONFIG --out OUT`` does.

    The output files of the CLI are written (summary.json, thermo.csv, histograms, profiles,
    plots, frames on their triggers, checkpoints every ``output.checkpoint_every`` steps and at
    the end; not the CLI's log.txt). Ctrl-C writes the checkpoint and raises
    ``KeyboardInterrupt`` (continue with ``restart=OUT/checkpoint.mmx``). Returns the summary
    as a dict. ``threads=0`` uses every core; ``overwrite`` and ``force`` as ``--overwrite``
    and ``--force`` (see :class:`Simulation`).
    """
    sim = Simulation(config, toml=toml, set=set, threads=threads, restart=restart, out=out,
                     overwrite=overwrite, force=force)
    try:
        sim.run()
    except KeyboardInterrupt:
        sim.save_checkpoint(os.path.join(os.fspath(out), "checkpoint.mmx"))
        raise
    return sim.finish()


class Simulation:
    """A run of a configuration, advanced from Python.

    Build one with :meth:`from_file`, :meth:`from_toml` or :meth:`from_dict`. The plan of the
    configuration (``run.equilibration_steps + run.steps``) bounds the run; :meth:`run` advances
    it, :meth:`finish` ends it and returns the summary.

    Arrays (``positions``, ``velocities``, ``phi``, ``mass``, ``h``, ``density``, ``tags``,
    ``kind``) are **copies** of the state when read, in increasing tag order, writable; change
    the state only through :meth:`set_phi` and :meth:`set_velocities`.
    """

    def __init__(self, config: Union[PathLike, Mapping[str, Any], None] = None, *,
                 toml: Optional[str] = None, set: Overrides = None, threads: int = 0,
                 restart: Optional[PathLike] = None, out: Optional[PathLike] = None,
                 overwrite: bool = False, force: bool = False):
        """A simulation of ``config`` (a TOML file's path or a dict) or of ``toml`` (TOML text).

        ``set``: overrides as ``mesomix run --set`` takes them (``{"run.steps": 100}`` or
        ``["run.steps=100"]``). ``threads``: 0 for every core. ``restart``: a checkpoint to
        continue (bit-identical to the run that wrote it). ``out``: a directory for the frames
        on their triggers (``output.xyz_every`` …) and, at :meth:`finish`, every output file of
        the CLI. Raises :class:`ConfigError` for a configuration with problems, and
        :class:`RunError` before anything is allocated or written, as ``mesomix run`` does, for
        a run whose memory estimate exceeds what the machine has (``force=True`` runs it
        anyway), a restart that does not fit the configuration, or an earlier run's outputs in
        ``out`` (``overwrite=True`` replaces them).
        """
        text, source = _source(config, toml)
        self._sim = _mesomix.Simulation(
            text, source, _overrides(set), int(threads),
            None if restart is None else os.fspath(restart),
            None if out is None else os.fspath(out), bool(overwrite), bool(force))
        self._summary: Optional[Dict[str, Any]] = None
        self._chunk = 1

    @classmethod
    def from_file(cls, path: PathLike, **kw: Any) -> "Simulation":
        """A simulation of the TOML file ``path`` (keywords as for the constructor)."""
        return cls(path, **kw)

    @classmethod
    def from_toml(cls, text: str, **kw: Any) -> "Simulation":
        """A simulation of the TOML text ``text``."""
        return cls(toml=text, **kw)

    @classmethod
    def from_dict(cls, config: Mapping[str, Any], **kw: Any) -> "Simulation":
        """A simulation of a configuration dict (the TOML file's tables as nested dicts)."""
        return cls(dict(config), **kw)

    # -- stepping ------------------------------------------------------------------------------

    def run(self, steps: Optional[int] = None, *,
            callback: Optional[Callable[["Simulation"], Any]] = None,
            every: int = 1000) -> int:
        """Take ``steps`` steps (default: the rest of the plan); returns the steps taken.

        With ``callback``, ``callback(self)`` is called every ``every`` steps (counted from the
        start of the run) and after the last step; returning ``False`` stops the run there.
        Ctrl-C raises ``KeyboardInterrupt`` at a step boundary with the state intact (the run
        can go on). The GIL is released while stepping.
        """
        remaining = self._sim.remaining()
        steps = remaining if steps is None else int(steps)
        if steps < 0 or steps > remaining:
            raise ValueError(
                f"cannot take {steps} steps: {remaining} remain in the plan "
                f"(run.equilibration_steps + run.steps); raise run.steps for a longer run")
        if every < 1:
            raise ValueError(f"every = {every}: give a positive number of steps")
        done = 0
        while done < steps:
            now = self._sim.steps_done()
            k = min(self._chunk, steps - done)
            if callback is not None:
                k = min(k, every - now % every)
            seconds = self._sim.advance(k)
            done += k
            # Chunks of about CHUNK_SECONDS: Ctrl-C and the callback are seen that often.
            per_step = seconds / k
            self._chunk = max(1, min(int(CHUNK_SECONDS / per_step) if per_step > 0 else 1 << 20,
                                     2 * self._chunk))
            if callback is not None and ((now + k) % every == 0 or done == steps):
                if callback(self) is False:
                    break
        return done

    def finish(self) -> Dict[str, Any]:
        """End the run (it must have reached the end of its plan): the summary, as the dict of
        ``summary.json``. With ``out``, writes every output file of the CLI there."""
        if self._summary is None:
            self._summary = json.loads(self._sim.finish())
        return self._summary

    @property
    def summary(self) -> Optional[Dict[str, Any]]:
        """The summary once :meth:`finish` was called, else ``None``."""
        return self._summary

    def save_checkpoint(self, path: PathLike) -> None:
        """Write a checkpoint of the state now (``Simulation(..., restart=path)`` and
        ``mesomix run --restart`` continue it bit for bit)."""
        self._sim.save_checkpoint(os.fspath(path))

    # -- the state -----------------------------------------------------------------------------

    @property
    def steps_done(self) -> int:
        """Steps done since the start of the run (a restart counts those before it)."""
        return self._sim.steps_done()

    @property
    def remaining(self) -> int:
        """Steps left in the plan."""
        return self._sim.remaining()

    @property
    def total_steps(self) -> int:
        """Steps of the whole plan (``run.equilibration_steps + run.steps``)."""
        return self._sim.total_steps()

    @property
    def time(self) -> float:
        """Simulated time (steps × Δt)."""
        return self._sim.time()

    @property
    def threads(self) -> int:
        """Threads stepping."""
        return self._sim.threads()

    @property
    def trajectory_hash(self) -> str:
        """The hash of every particle's tag, position, velocity and φ bits, as 16 hex digits:
        summary.json's ``trajectory_hash`` (the CLI's, for the same configuration)."""
        return self._sim.trajectory_hash()

    def __len__(self) -> int:
        return self._sim.len()

    def _field(self, name: str, dtype: Any, width: int = 1) -> np.ndarray:
        a = np.frombuffer(self._sim.field(name), dtype=dtype)
        return a.reshape(-1, width) if width > 1 else a

    @property
    def positions(self) -> np.ndarray:
        """Positions, (N, 3) float64, tag order (a copy)."""
        return self._field("pos", "<f8", 3)

    @property
    def velocities(self) -> np.ndarray:
        """Velocities, (N, 3) float64, tag order (a copy)."""
        return self._field("vel", "<f8", 3)

    @property
    def phi(self) -> np.ndarray:
        """Solute mass fractions φ, (N,) float64, tag order (a copy)."""
        return self._field("phi", "<f8")

    @property
    def mass(self) -> np.ndarray:
        """Particle masses, (N,) float64, tag order (a copy)."""
        return self._field("mass", "<f8")

    @property
    def h(self) -> np.ndarray:
        """Smoothing lengths, (N,) float64, tag order (a copy)."""
        return self._field("h", "<f8")

    @property
    def density(self) -> np.ndarray:
        """SPH mass densities ρ of the last density pass, (N,) float64, tag order (a copy)."""
        return self._field("rho", "<f8")

    @property
    def tags(self) -> np.ndarray:
        """Particle tags, (N,) uint64, increasing (the order of every array)."""
        return self._field("tag", "<u8")

    @property
    def kind(self) -> np.ndarray:
        """Particle kinds, (N,) uint8: 0 fluid, 1 wall (the ``KIND_*`` constants)."""
        return self._field("kind", "u1")

    KIND_FLUID = 0
    KIND_WALL = 1

    def set_phi(self, phi: Iterable[float]) -> None:
        """Set the fluid particles' φ between steps: one value per particle in tag order (as
        :attr:`phi` gives them; the walls' entries are not used — a wall's φ is its boundary
        value). Each fluid value must be finite and in [0, 1]; nothing changes otherwise
        (``ValueError`` naming the first bad entry)."""
        a = np.ascontiguousarray(phi, dtype="<f8")
        if a.shape != (len(self),):
            raise ValueError(f"phi has shape {a.shape}; give ({len(self)},), tag order")
        self._sim.set_phi(a.tobytes())

    def set_velocities(self, velocities: Iterable[Sequence[float]]) -> None:
        """Set the fluid particles' velocities between steps: (N, 3) in tag order (walls'
        entries not used). Every component must be finite; nothing changes otherwise."""
        a = np.ascontiguousarray(velocities, dtype="<f8")
        if a.shape != (len(self), 3):
            raise ValueError(f"velocities have shape {a.shape}; give ({len(self)}, 3), tag order")
        self._sim.set_velocities(a.tobytes())

    # -- logs and profiles ---------------------------------------------------------------------

    @property
    def thermo(self) -> Dict[str, np.ndarray]:
        """The thermo log so far (thermo.csv's columns as arrays: step, time, temperature,
        pressure, density_mean, density_std, solute; temperature_xyz as (rows, 3))."""
        rows = json.loads(self._sim.thermo_json())
        keys = ["step", "time", "temperature", "pressure", "density_mean", "density_std",
                "solute"]
        out = {k: np.array([r[k] for r in rows], dtype=float) for k in keys}
        out["step"] = out["step"].astype(np.int64)
        out["temperature_xyz"] = np.array([r["temperature_xyz"] for r in rows],
                                          dtype=float).reshape(-1, 3)
        return out

    @property
    def profiles(self) -> List[Dict[str, Any]]:
        """The finished run's profiles: per ``[[profile]]`` its name, axis and windows, each
        window with its span, samples and per-bin arrays (x, count, density, phi, phi_stderr,
        vx, vy, vz, h) as profiles/*.csv has them. After :meth:`finish` only."""
        profs = json.loads(self._sim.profiles_json())
        for p in profs:
            for w in p["windows"]:
                for k in ("x", "count", "density", "phi", "phi_stderr", "vx", "vy", "vz", "h"):
                    w[k] = np.array([np.nan if v is None else v for v in w[k]], dtype=float)
        return profs

    def __repr__(self) -> str:
        return (f"<mesomix.Simulation: {len(self)} particles, step {self.steps_done} of "
                f"{self.total_steps}, {self.threads} threads>")


class _Validate:
    """The validations of ``mesomix validate`` (``mesomix.validate.fig1(quick=True)``)."""

    @staticmethod
    def fig1(quick: bool = True, motion: str = "fixed", threads: int = 0,
             out: Optional[PathLike] = None, seed: int = 0,
             masses: Sequence[float] = ()) -> List[Dict[str, Any]]:
        """The paper's Fig. 1 (φ variance against Eq. (31) per scheme, mass and φ̄):
        ``mesomix validate fig1 [--quick] [--motion moving] [--seed S]``. Returns the table's
        rows as dicts (``verdict``: "pass", "fail" or "unresolved" — the sampling error too
        large for the row to be judged; ``pass``: not failed); plots and tables go to ``out``
        (a temporary directory if not given). ``seed`` ≠ 0: an independent sample. ``masses``:
        the rows to run (``--mass``; 25, 100, 200; empty: all), each as in the whole table."""
        if motion not in ("fixed", "moving"):
            raise ValueError(f"motion = {motion!r}: give 'fixed' or 'moving'")
        out = tempfile.mkdtemp(prefix="mesomix-fig1-") if out is None else os.fspath(out)
        return json.loads(_mesomix.validate_fig1(bool(quick), motion == "moving", threads, out,
                                                  int(seed), [float(m) for m in masses]))


validate = _Validate()
