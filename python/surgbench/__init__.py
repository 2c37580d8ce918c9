"""surgbench from Python: scenarios, their metrics and traces, and a Gymnasium environment.

    import surgbench
    s = surgbench.load("paper_assisted", overrides={"tracker.rate_hz": 250})
    metrics = s.run(seed=1, repeats=5)      # the object of `surgbench run --json`
    tr = s.trace(seed=1)                    # numpy arrays per physics step

The environment is registered with Gymnasium on import (when Gymnasium is installed):
``gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted")``; see ``surgbench.gym``
and docs/python.md.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterable, Mapping, Optional, Union

import numpy as np

from . import _native
from ._native import DivergedError

__version__ = _native.__version__
__all__ = ["load", "Scenario", "Trace", "DivergedError", "builtin_scenarios"]

PathLike = Union[str, "os.PathLike[str]"]


def builtin_scenarios() -> list:
    """The names of the built-in scenarios (``load`` takes them as well as files)."""
    return list(_native.builtin_scenarios())


def _arrays(raw: Mapping[str, Any]) -> Dict[str, np.ndarray]:
    out = {}
    for name, (buf, width) in raw.items():
        a = np.frombuffer(buf, dtype=np.float64)
        out[name] = a if width == 1 else a.reshape(-1, width)
    return out


class Trace:
    """One repetition, step by step: numpy arrays over its measured physics steps.

    Per step (``len(trace)`` rows): ``t_s``; ``burr_task_mm`` (n×3: along the path, lateral,
    depth, in the path's local frame); ``on_path`` (1 where 0 ≤ x ≤ path length, the samples
    the paper's metric counts); ``combined_mm`` (√(y² + z²)); ``slider_mm`` and
    ``slider_cmd_mm`` (n×3); ``cutting_force_n`` (n×3, world); ``penetration_mm`` (beyond the
    safety boundary, ≤ 0 is safe); ``spindle_on``; ``loop_error_mm``.

    ``tracker``: the tracker frames the controller received, one row each: ``step`` (the
    measured step it arrived at), ``t_measured_s``, ``t_delivered_s``, ``base`` and ``bone``
    (n×7: x, y, z in mm, then qw, qx, qy, qz; NaN where the marker was not seen).

    ``metrics``: the repetition's result, as in ``surgbench run --json``'s ``runs``.
    """

    def __init__(self, metrics: dict, steps: Dict[str, np.ndarray], tracker: Dict[str, np.ndarray]):
        self.metrics = metrics
        self.steps = steps
        self.tracker = tracker

    def __getitem__(self, name: str) -> np.ndarray:
        return self.steps[name]

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["steps"][name]
        except KeyError:
            raise AttributeError(name) from None

    def __len__(self) -> int:
        return len(self.steps["t_s"])

    def keys(self):
        return self.steps.keys()

    def errors(self) -> Dict[str, float]:
        """The path errors recomputed from the arrays as the bench computes them (mm): mean
        |depth|, mean |lateral| and mean combined distance over the on-path steps."""
        m = self.steps["on_path"] > 0.5
        b = self.steps["burr_task_mm"][m]
        return {
            "depth_mm": float(np.mean(np.abs(b[:, 2]))) if len(b) else 0.0,
            "horizontal_mm": float(np.mean(np.abs(b[:, 1]))) if len(b) else 0.0,
            "combined_mm": float(np.mean(self.steps["combined_mm"][m])) if len(b) else 0.0,
            "samples": int(m.sum()),
        }


def _check_seed(seed) -> None:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or not 0 <= seed < 2**64):
        raise ValueError(f"seed = {seed!r}: must be an integer 0 ≤ seed ≤ 2⁶⁴ − 1")


class Scenario:
    """A loaded, validated and compiled scenario (``surgbench.load``)."""

    def __init__(self, native: "_native.Scenario"):
        self._native = native

    @property
    def name(self) -> str:
        return self._native.name

    @property
    def file(self) -> str:
        return str(self._native.file)

    @property
    def seed(self) -> int:
        return self._native.seed

    @property
    def repeats(self) -> int:
        return self._native.repeats

    @property
    def text(self) -> str:
        """The scenario as validated, overrides included (TOML)."""
        return self._native.text

    def run(
        self,
        seed: Optional[int] = None,
        repeats: Optional[int] = None,
        seeds: Optional[Iterable[int]] = None,
    ) -> dict:
        """Runs the repetitions (in parallel, without the GIL) and returns the metrics: the
        object ``surgbench run --json`` prints for this scenario, as Python objects.

        ``seed``/``repeats`` as ``run --seed/--repeats`` (the scenario's by default), or
        ``seeds``: consecutive seeds (``range(10, 20)``), the same as ``seed=10, repeats=10``.
        """
        if seeds is not None:
            seeds = [int(s) for s in seeds]
            if seed is not None or repeats is not None:
                raise ValueError("seeds: give seeds, or seed and repeats, not both")
            if not seeds or any(b != a + 1 for a, b in zip(seeds, seeds[1:])):
                raise ValueError(
                    f"seeds = {seeds[:5]}…: must be consecutive integers (repetition k runs seed + k)"
                )
            seed, repeats = seeds[0], len(seeds)
        _check_seed(seed)
        return json.loads(self._native.run_json(seed, repeats))

    def trace(self, seed: Optional[int] = None) -> Trace:
        """Runs one repetition (``seed``, the scenario's first by default) and returns its
        per-step arrays and tracker frames (``Trace``)."""
        _check_seed(seed)
        metrics, steps, tracker = self._native.trace_raw(seed)
        return Trace(json.loads(metrics), _arrays(steps), _arrays(tracker))

    def __repr__(self) -> str:
        return f"surgbench.Scenario({self.name!r}, file={self.file!r})"


def load(scenario: PathLike, overrides: Optional[Mapping[str, Any]] = None) -> Scenario:
    """Loads a scenario: a TOML file, or a built-in scenario's name (``"paper_assisted"``).

    ``overrides``: scenario keys as in the TOML, dotted (``{"tracker.rate_hz": 250,
    "controller.kind": "imu_fusion"}``), checked as the file's own keys are. A bad key or
    value raises ``ValueError`` with the message ``surgbench run --set`` gives.
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ValueError("overrides: a dict of scenario keys and values")
    return Scenario(_native.load(os.fspath(scenario), dict(overrides) if overrides else None))


def _register() -> None:
    try:
        import gymnasium
    except ImportError:
        return
    if "surgbench/Grinding-v0" not in gymnasium.registry:
        gymnasium.register(id="surgbench/Grinding-v0", entry_point="surgbench.gym:GrindingEnv")


_register()
