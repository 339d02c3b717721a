"""hac for Python: certified hierarchical adaptive flight controllers from a ``.spec`` file.

The synthesis, the certificate, the controller and the simulation are hac's own (the Rust
library, through ``hac._hac``); this module turns what they return into numpy arrays and Python
exceptions. Units: matrices are in the spec's base units (rad, s, and ft or m), as in
``hac synth --json``; traces are in the display units the spec declares, as in ``hac sim``'s CSV.

    import hac
    design = hac.synth("specs/b747.spec")
    K_x = design["longitudinal"]["inner"]["Kx"]          # numpy array, n x m
    c = design.controller("longitudinal")
    u = c.step(y_p, z_p, y_g, command)                   # numpy in, numpy out
    trace = hac.sim("specs/b747.spec", "inner")          # dict of numpy arrays
"""

from __future__ import annotations

import json
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import _hac

__all__ = [
    "SpecError",
    "SynthesisError",
    "FlightError",
    "Summary",
    "Design",
    "Controller",
    "LinearPlant",
    "Trace",
    "check",
    "synth",
    "sim",
]


class SpecError(ValueError):
    """A spec hac cannot read: the same text as the CLI (``file:line:col: error: ...``), and
    the first error's place as ``file``, ``line``, ``column`` and ``message`` (``errors`` has
    them all, as tuples)."""

    def __init__(self, text: str, errors: Sequence[Tuple[str, int, int, str]]):
        super().__init__(text)
        self.text = text
        self.errors: List[Tuple[str, int, int, str]] = [tuple(e) for e in errors]  # type: ignore[misc]
        first = self.errors[0] if self.errors else ("", 0, 0, text)
        self.file, self.line, self.column, self.message = first


class SynthesisError(RuntimeError):
    """A design that does not certify: a failed control assumption (named, with the numbers that
    show it), a knob, an LMI, a certificate check. ``messages`` has one entry per failure."""

    def __init__(self, text: str, messages: Sequence[str]):
        super().__init__(text)
        self.messages = list(messages)


class FlightError(RuntimeError):
    """A scenario that cannot be flown (set-up errors; divergence is an outcome, not an error)."""


def _raise(e: Exception) -> None:
    if isinstance(e, _hac.RawSpecError):
        text, errors = e.args
        raise SpecError(text, errors) from None
    if isinstance(e, _hac.RawSynthError):
        text, messages = e.args
        raise SynthesisError(text, messages) from None
    if isinstance(e, _hac.RawFlyError):
        raise FlightError(*e.args) from None
    raise e


def _arrays(v: Any) -> Any:
    """JSON to Python: rectangular lists of numbers become float arrays (matrices and vectors),
    everything else stays (dicts recursively)."""
    if isinstance(v, dict):
        return {k: _arrays(x) for k, x in v.items()}
    if isinstance(v, list):
        if v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            return np.array(v, dtype=float)
        if v and all(isinstance(r, list) for r in v):
            rows = [_arrays(r) for r in v]
            if all(isinstance(r, np.ndarray) and r.ndim == 1 for r in rows) and len(
                {r.shape for r in rows}
            ) == 1:
                return np.vstack(rows)
            return rows
        return [_arrays(x) for x in v]
    return v


class Summary(dict):
    """What hac understood of a spec (``hac check --json``): ``title``, ``units``,
    ``subsystems`` (names, dimensions, states, inputs, outputs), ``scenarios``, ``vehicle``."""

    def __repr__(self) -> str:
        subs = ", ".join(s["name"] for s in self.get("subsystems", []))
        return f"<hac.Summary {self.get('title')!r}: subsystems {subs}; {len(self.get('scenarios', []))} scenarios>"


def check(spec: str) -> Summary:
    """Read and check a spec, from a path or from its text. Raises :class:`SpecError`."""
    try:
        return Summary(json.loads(_hac.check_json(str(spec))))
    except Exception as e:  # noqa: BLE001 - re-raised as hac's own types
        _raise(e)
        raise


class Controller:
    """The runtime controller of one subsystem (``hac_runtime::controller::Controller``, not a
    Python copy). ``step`` takes the measured inner outputs ``y_p``, the regulated inner outputs
    ``z_p``, the outer measured outputs ``y_g`` (empty without an outer loop) and the command
    (``z_g,cmd`` with the outer loop closed, ``z_p,cmd`` with it open), all deviations from trim
    in base units, and returns ``u`` to hold over the sample. A non-finite or wrongly sized input
    raises ``ValueError`` and leaves the state as it was."""

    def __init__(self, raw: Any, name: str):
        self._raw = raw
        self.name = name

    def step(self, y_p: Any, z_p: Any, y_g: Any, command: Any) -> np.ndarray:
        nd = np.ndarray
        args = [a if type(a) is nd else np.asarray(a, dtype=float) for a in (y_p, z_p, y_g, command)]
        try:
            # 1-D float64 arrays go straight to the runtime (about 1.8 us a call).
            return self._raw.step(*args)
        except TypeError:
            # Another dtype, shape or layout: convert, and let the runtime check the sizes.
            f = lambda a: np.ascontiguousarray(a, dtype=float).reshape(-1)  # noqa: E731
            return self._raw.step(*(f(a) for a in args))

    def reset(self) -> None:
        """Back to the initial state (zero states, Theta = 0); the switches are kept."""
        self._raw.reset()

    adaptation = property(
        lambda self: self._raw.adaptation,
        lambda self, on: setattr(self._raw, "adaptation", bool(on)),
        doc="Adaptation on (Theta integrated) or off (frozen).",
    )
    outer_loop = property(
        lambda self: self._raw.outer_loop,
        lambda self, on: setattr(self._raw, "outer_loop", bool(on)),
        doc="Outer loop closed (command is z_g,cmd) or open (command is z_p,cmd).",
    )
    limiter = property(
        lambda self: self._raw.limiter,
        lambda self, on: setattr(self._raw, "limiter", bool(on)),
        doc="State limiter on or off (acts only with a limiter and the outer loop closed).",
    )

    @property
    def sizes(self) -> Tuple[int, int, int, int]:
        """Lengths of y_p, z_p, y_g and of the command in the current mode."""
        return self._raw.sizes

    @property
    def dt(self) -> float:
        """Sample period (s)."""
        return self._raw.dt

    @property
    def state(self) -> np.ndarray:
        """The whole discrete state, as the runtime holds it."""
        return self._raw.state

    @property
    def x_m(self) -> np.ndarray:
        """The reference-model state x_m."""
        return self._raw.x_m

    @property
    def theta(self) -> np.ndarray:
        """The adaptive parameters Theta (n x m)."""
        return self._raw.theta

    def __repr__(self) -> str:
        return (
            f"<hac.Controller {self.name}: dt {self.dt} s, adaptation {self.adaptation}, "
            f"outer loop {self.outer_loop}>"
        )


class Design:
    """A certified design (``hac synth --json`` as numpy arrays). ``design[name]`` is one
    subsystem's dict: ``inner`` (A, B, C, Kx, L, S1, Px, Gamma, ...), ``outer`` (Pg, Sg, Lg, Ly,
    ...), ``limiter``, ``certificate`` (``checks`` with value, bound and source; ``holds``),
    ``margins``, ``modes``, ``transmission_zeros``, ``law``, ``dims``."""

    def __init__(self, raw: Any):
        self._raw = raw
        self.json: Dict[str, Any] = json.loads(raw.json())
        self.subsystems: Dict[str, Dict[str, Any]] = {
            s["name"]: _arrays(s) for s in self.json["subsystems"]
        }

    def __getitem__(self, subsystem: str) -> Dict[str, Any]:
        return self.subsystems[subsystem]

    def controller(self, subsystem: str, limiter: Optional[str] = None) -> Controller:
        """The runtime controller of ``subsystem`` (with the named state limiter, if any)."""
        return Controller(self._raw.controller(subsystem, limiter), subsystem)

    def linear_plant(self, scenario: str) -> "LinearPlant":
        """The linear plant (1.6) that ``scenario`` flies (coupled or not, as its ``model``),
        integrated by the engine's own RK4 with the engine's substeps: for loops written in
        Python that must match ``hac sim`` exactly."""
        raw, substeps = self._raw.linear_plant(scenario)
        return LinearPlant(raw, substeps)

    def sim(self, scenario: str) -> "Trace":
        """Fly one of the spec's scenarios with this design."""
        try:
            names, units, per_base, data, outcome = self._raw.sim(scenario)
        except Exception as e:  # noqa: BLE001
            _raise(e)
            raise
        return Trace(names, units, per_base, data, json.loads(outcome))

    def __repr__(self) -> str:
        parts = []
        for name, s in self.subsystems.items():
            holds = s["certificate"]["holds"]
            kx = s["inner"]["Kx"]
            parts.append(f"{name}: certified {holds}, K_x {kx.shape[0]}x{kx.shape[1]}")
        return f"<hac.Design {self.json['spec']}: " + "; ".join(parts) + ">"


class LinearPlant:
    """The design model (1.6) of every subsystem, as a scenario flies it. ``state`` is the
    integrated state, ``design_states(k)`` subsystem ``k``'s ``(x_p, x_g)``, ``advance(u, dt)``
    integrates over ``dt`` with ``u`` (every subsystem's, concatenated) held, in ``substeps`` RK4
    steps, and ``set_uncertainty(k, Lambda, Psi_p)`` switches the matched uncertainty on."""

    def __init__(self, raw: Any, substeps: int):
        self._raw = raw
        self.substeps = substeps

    @property
    def state(self) -> np.ndarray:
        return self._raw.state

    def design_states(self, sub: int = 0) -> Tuple[np.ndarray, np.ndarray]:
        return self._raw.design_states(sub)

    def advance(self, u: Any, dt: float) -> None:
        self._raw.advance(np.ascontiguousarray(u, dtype=float).reshape(-1), dt, self.substeps)

    def set_uncertainty(self, sub: int, lam: Any, psi_p: Any) -> None:
        lam = np.atleast_2d(np.asarray(lam, dtype=float))
        psi = np.asarray(psi_p, dtype=float)
        psi = psi.reshape(psi.shape[0], -1)
        self._raw.set_uncertainty(sub, lam.tolist(), psi.tolist())


class Trace(dict):
    """A flown scenario: column name to numpy array (``t`` first), in the spec's display units
    (``units[name]``, None for base units): the values of ``hac sim``'s CSV. ``base[name]`` has
    the same column in base units (rad, s, ft or m), as the controller saw it. ``outcome``:
    ``completed``, ``diverged_at``, ``reason``, ``samples``, ``as_expected``. ``to_pandas()``
    gives a DataFrame when pandas is installed."""

    def __init__(
        self,
        names: List[str],
        units: List[Optional[str]],
        per_base: List[float],
        data: np.ndarray,
        outcome: Dict[str, Any],
    ):
        self.base: Dict[str, np.ndarray] = {n: data[:, i].copy() for i, n in enumerate(names)}
        # The CSV's display value is base * per_base, one IEEE multiplication: the same here.
        super().__init__((n, self.base[n] * f) for n, f in zip(names, per_base))
        self.units: Dict[str, Optional[str]] = dict(zip(names, units))
        self.outcome = outcome

    def to_pandas(self):  # type: ignore[no-untyped-def]
        import pandas as pd  # optional

        return pd.DataFrame(dict(self))


def synth(spec: str) -> Design:
    """Synthesise and certify every subsystem of a spec (a path or its text). Raises
    :class:`SpecError` or :class:`SynthesisError`."""
    try:
        return Design(_hac.synth(str(spec)))
    except Exception as e:  # noqa: BLE001
        _raise(e)
        raise


def sim(spec: str, scenario: str) -> Trace:
    """Fly one scenario of a spec (synthesised first)."""
    return synth(spec).sim(scenario)
