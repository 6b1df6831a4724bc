"""Suture needle path planning for any robot with a needle driver.

Python bindings of the Rust crate ``needle-planner`` (sequential convex programming over SE(3),
after Sen 2016, *Surgical Automation for Multilateral Multi-Throw Suturing*, chapters 3-4).

Frames and units
----------------
* SI throughout: metres, radians, curvature in 1/m.
* Every pose is a needle **tip** pose in a world frame of your choice: ``x`` is the forward
  tangent (the direction the tip moves when the needle is driven tip first), ``y`` points to the
  centre of curvature, ``z`` is the normal of the needle's plane.
* A pose is given either as a 4x4 homogeneous matrix (array-like) or as a pair
  ``(position, quaternion)`` with the quaternion ``[x, y, z, w]`` (scalar last, as ROS and
  SciPy's ``Rotation.as_quat``). Plans come back as numpy arrays: ``poses`` ``(T+1, 4, 4)``,
  ``positions`` ``(T+1, 3)``, ``quaternions`` ``(T+1, 4)``.

Functions
---------
* :func:`plan_wound` -- every throw of a wound described as a dict (the ``needle-plan`` CLI's
  JSON schema; numpy arrays allowed), a JSON string or a path to a JSON file.
* :func:`plan_throw` -- one throw between an entry and an exit pose.
* :func:`replan_from` -- the rest of a throw from a measured tip pose (rolling horizon).
* :func:`default_settings` -- the solver settings ``settings=`` may override.

Every solve releases the GIL: several threads can plan at once.

Errors
------
All errors derive from :class:`PlanError`. Bad input raises :class:`InvalidInput` (also a
``ValueError``) whose ``field`` names the input at fault, e.g.
``InvalidInput: invalid input `depth`: NaN is not a finite number``. A refusal with a proof
(depth beyond every catalogue needle, bite wider than any needle spans, an obstacle covering the
bite) raises :class:`Infeasible`; a problem the planner could not solve without a proof raises
:class:`NotConverged` (``tried`` lists what it tried); ``step`` outside a plan raises
:class:`StepOutOfRange` (also an ``IndexError``).
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import ThrowPlan, WoundPlan

__all__ = [
    "plan_wound",
    "plan_throw",
    "replan_from",
    "default_settings",
    "pose_matrix",
    "ThrowPlan",
    "WoundPlan",
    "PlanError",
    "InvalidInput",
    "InvalidSettings",
    "Infeasible",
    "NotConverged",
    "SolverError",
    "StepOutOfRange",
]

__version__ = _native.__version__


class PlanError(Exception):
    """Base class of every planner error.

    Attributes: ``kind`` (the error's kind as the Rust crate names it), ``field`` (the input at
    fault, or ``None``), ``throw`` (the throw's index along the wound, or ``None``), ``tried``
    (what the planner tried before giving up; empty unless :class:`NotConverged`).
    """

    def __init__(self, message: str, kind: str = "plan_error", field: Optional[str] = None,
                 throw: Optional[int] = None, tried: Sequence[str] = ()):
        super().__init__(message)
        self.kind = kind
        self.field = field
        self.throw = throw
        self.tried = list(tried)


class InvalidInput(PlanError, ValueError):
    """An input value is out of its domain; ``field`` names it (e.g. ``spline[1][2]``)."""


class InvalidSettings(InvalidInput):
    """A solver setting is unknown or out of its domain; ``field`` names it."""


class Infeasible(PlanError):
    """Proven: no plan exists (a certificate); ``field`` names the input that makes it so."""


class NotConverged(PlanError):
    """The planner found no plan and has no proof that none exists; ``tried`` says what it tried."""


class SolverError(PlanError, RuntimeError):
    """The convex solver (clarabel) refused a subproblem."""


class StepOutOfRange(PlanError, IndexError):
    """A re-plan was asked for at a step outside the plan."""


_KINDS = {
    "invalid_input": InvalidInput,
    "invalid_settings": InvalidSettings,
    "infeasible": Infeasible,
    "not_converged": NotConverged,
    "solver": SolverError,
    "step_out_of_range": StepOutOfRange,
}


def _raise_mapped(err: _native.NativePlanError) -> None:
    kind, field, message, throw, tried = err.args
    cls = _KINDS.get(kind, PlanError)
    raise cls(message, kind=kind, field=field, throw=throw, tried=tried) from None


def _plain(value: Any) -> Any:
    """Numpy arrays and scalars inside a wound description, as plain Python values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _invalid(field: str, reason: str) -> InvalidInput:
    return InvalidInput(f"invalid input `{field}`: {reason}", kind="invalid_input", field=field)


def pose_matrix(pose: Any, field: str = "pose") -> np.ndarray:
    """A pose as a 4x4 homogeneous matrix (float64).

    ``pose`` is a 4x4 array-like, or ``(position, quaternion)`` with ``position`` (3,) in metres
    and ``quaternion`` (4,) ``[x, y, z, w]`` (normalised here; it must not be zero).

    Raises :class:`InvalidInput` naming ``field`` for any other shape or a non-finite value.
    """
    if isinstance(pose, (tuple, list)) and len(pose) == 2:
        try:
            position = np.asarray(pose[0], dtype=float).reshape(-1)
            quat = np.asarray(pose[1], dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise _invalid(field, "expected (position[3], quaternion[x, y, z, w])") from None
        if position.shape != (3,) or quat.shape != (4,):
            raise _invalid(field, "expected (position[3], quaternion[x, y, z, w])")
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(quat))):
            raise _invalid(field, "NaN or infinite value")
        norm = float(np.linalg.norm(quat))
        if norm < 1e-12:
            raise _invalid(field, "the quaternion is zero")
        x, y, z, w = quat / norm
        m = np.eye(4)
        m[:3, :3] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
        m[:3, 3] = position
        return m
    try:
        m = np.asarray(pose, dtype=float)
    except (TypeError, ValueError):
        raise _invalid(field, "expected a 4x4 matrix or (position, quaternion)") from None
    if m.shape != (4, 4):
        raise _invalid(field, f"expected a 4x4 matrix or (position, quaternion), got shape {m.shape}")
    return m


def _settings(settings: Optional[Mapping[str, Any]]) -> Optional[dict]:
    if settings is None:
        return None
    if not isinstance(settings, Mapping):
        raise InvalidSettings("invalid setting `settings`: expected a dict", kind="invalid_settings",
                              field="settings")
    return {str(k): _plain(v) for k, v in settings.items()}


def default_settings() -> dict:
    """The solver's default settings (``steps``, trust region, penalties, ...) as a dict."""
    return _native.default_settings()


def plan_wound(wound: Union[Mapping[str, Any], str, os.PathLike],
               settings: Optional[Mapping[str, Any]] = None) -> WoundPlan:
    """Plans every throw of a wound.

    ``wound`` is a dict in the ``needle-plan`` JSON schema (``spline`` (N, 3) m, ``depth``,
    ``width``, ``pitch`` m, ``entry`` and ``exit`` as ``{"position", "tangent", "plane_normal"}``,
    and the optional keys of ``planner/src/wound.rs``; numpy arrays allowed), a JSON string, or
    the path of a JSON file. ``settings`` overrides :func:`default_settings` keys (e.g.
    ``{"steps": 30}``).

    Returns a :class:`WoundPlan` (``throws``, ``needle``, ``wound_length``, ``pitch``,
    ``thread_per_throw``, ``notes``, ``to_dict()`` = the CLI's JSON).
    """
    if isinstance(wound, os.PathLike) or (isinstance(wound, str) and not wound.lstrip().startswith("{")):
        path = os.fspath(wound)
        try:
            with open(path, encoding="utf-8") as f:
                wound = f.read()
        except OSError as e:
            raise _invalid("wound", f"cannot read {path}: {e}") from None
    elif isinstance(wound, Mapping):
        wound = _plain(wound)
        # a NaN cannot pass through JSON: hand the dict over as it is
    try:
        return _native.plan_wound(wound, _settings(settings))
    except _native.NativePlanError as e:
        _raise_mapped(e)
        raise  # unreachable: _raise_mapped always raises


def plan_throw(entry: Any, exit: Any, *, needle: Optional[Mapping[str, float]] = None,
               gamma: Union[None, float, Mapping[str, float]] = None, grip_length: float = 0.003,
               safety_margin: float = 0.0005,
               entry_tolerance: Optional[Sequence[float]] = (1e-4, 1e-2),
               exit_tolerance: float = 1e-4, exit_orientation_tolerance: Optional[float] = None,
               settings: Optional[Mapping[str, Any]] = None) -> ThrowPlan:
    """Plans one throw from ``entry`` to ``exit`` (tip poses: 4x4 or (position, quaternion)).

    * ``needle``: ``None`` = choose from the default catalogue (10-80 mm; 1/4, 3/8, 1/2 circle);
      ``{"radius": m, "arc_fraction": f}`` or ``{"length": m, "arc_fraction": f}`` = that needle.
    * ``gamma``: ``None`` = linear from ``4 / chord`` to 0; a number = linear from it to 0 (0:
      the needle's natural arc); ``{"start", "end", "ramp_length"}`` (1/m, 1/m, m) = monotone
      with an end value.
    * ``grip_length``, ``safety_margin``: m.
    * ``entry_tolerance``: ``(position m, orientation rad)``, or ``None`` for an entry fixed
      exactly at ``entry``; ``exit_tolerance``: position, m; ``exit_orientation_tolerance``
      (rad) also constrains the exit's orientation.
    """
    e = pose_matrix(entry, "entry")
    x = pose_matrix(exit, "exit")
    tol = None if entry_tolerance is None else (float(entry_tolerance[0]), float(entry_tolerance[1]))
    try:
        return _native.plan_throw(
            e.tolist(), x.tolist(), needle=_plain(needle), gamma=_plain(gamma),
            grip_length=float(grip_length), safety_margin=float(safety_margin),
            entry_tolerance=tol, exit_tolerance=float(exit_tolerance),
            exit_orientation_tolerance=None if exit_orientation_tolerance is None
            else float(exit_orientation_tolerance),
            settings=_settings(settings))
    except _native.NativePlanError as err:
        _raise_mapped(err)
        raise


def replan_from(plan: ThrowPlan, step: int, measured: Any,
                settings: Optional[Mapping[str, Any]] = None) -> ThrowPlan:
    """Re-plans the rest of ``plan`` from the tip pose ``measured`` (4x4 or (position,
    quaternion)) reached at ``step``, keeping the plan's exit, needle and stay-out zones; the
    new plan starts exactly at ``measured`` and its ``start_step`` is ``plan.start_step + step``.

    Raises :class:`StepOutOfRange` if ``step`` is not inside the plan.
    """
    m = pose_matrix(measured, "measured")
    if not isinstance(step, (int, np.integer)) or step < 0:
        raise StepOutOfRange(f"re-plan step {step!r} is not a step index", kind="step_out_of_range",
                             field="step")
    try:
        return _native.replan_from(plan, int(step), m.tolist(), settings=_settings(settings))
    except _native.NativePlanError as err:
        _raise_mapped(err)
        raise
