"""Type stubs of ``needle_planner`` (SI units: m, rad, 1/m; tip poses; quaternions [x, y, z, w])."""

import os
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

#: A pose: a 4x4 homogeneous matrix, or (position[3] m, quaternion[x, y, z, w]).
Pose = Union[npt.ArrayLike, Tuple[npt.ArrayLike, npt.ArrayLike]]

class PlanError(Exception):
    kind: str
    field: Optional[str]
    throw: Optional[int]
    tried: list[str]
    def __init__(self, message: str, kind: str = ..., field: Optional[str] = ...,
                 throw: Optional[int] = ..., tried: Sequence[str] = ...) -> None: ...

class InvalidInput(PlanError, ValueError): ...
class InvalidSettings(InvalidInput): ...
class Infeasible(PlanError): ...
class NotConverged(PlanError): ...
class SolverError(PlanError, RuntimeError): ...
class StepOutOfRange(PlanError, IndexError): ...

class ThrowPlan:
    """One throw's plan."""
    @property
    def poses(self) -> npt.NDArray[np.float64]:
        """Tip poses (T+1, 4, 4), homogeneous, m."""
    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """Tip positions (T+1, 3), m."""
    @property
    def quaternions(self) -> npt.NDArray[np.float64]:
        """Tip orientations (T+1, 4), [x, y, z, w]."""
    @property
    def deviations(self) -> npt.NDArray[np.float64]:
        """Curvature deviations (T, 2), 1/m."""
    @property
    def gamma_bounds(self) -> npt.NDArray[np.float64]:
        """Deviation bounds (T,), 1/m."""
    @property
    def step_length(self) -> float:
        """Step length, m."""
    @property
    def curvature(self) -> float:
        """Path curvature, 1/m."""
    @property
    def trajectory_length(self) -> float:
        """Tip path length, m."""
    @property
    def swept_volume(self) -> float:
        """Swept volume of the needle in tissue, m^3."""
    @property
    def start_step(self) -> int:
        """Step of the original plan this one starts at."""
    @property
    def steps(self) -> int:
        """Number of steps T."""
    @property
    def needle(self) -> dict[str, float]:
        """{"radius": m, "arc_fraction": f, "length": m}."""
    @property
    def status(self) -> str:
        """"Converged", "MaxIterations", "Infeasible" or "NumericalError"."""
    @property
    def stats(self) -> dict[str, Any]:
        """Solver statistics (iterations, qp_solves, solve_time s, violations, ...)."""
    @property
    def needle_reason(self) -> Optional[str]:
        """Why this catalogue needle (None for a given needle)."""
    @property
    def notes(self) -> list[str]:
        """What the planner changed from the request."""
    def verify(self, samples_per_step: int = 16) -> dict[str, float]:
        """Independent check: worst violation per constraint group (m or rad; 0 = satisfied)."""
    def to_dict(self) -> dict[str, Any]:
        """The plan in the needle-plan CLI's JSON layout."""

class WoundPlan:
    """Every throw of a wound."""
    @property
    def throws(self) -> list[ThrowPlan]: ...
    @property
    def needle(self) -> dict[str, float]: ...
    @property
    def wound_length(self) -> float:
        """m."""
    @property
    def pitch(self) -> float:
        """m."""
    @property
    def thread_per_throw(self) -> float:
        """m."""
    @property
    def notes(self) -> list[str]: ...
    def to_dict(self) -> dict[str, Any]:
        """The plan in the needle-plan CLI's JSON layout."""
    def __len__(self) -> int: ...

def pose_matrix(pose: Pose, field: str = ...) -> npt.NDArray[np.float64]:
    """A pose as a 4x4 matrix; InvalidInput naming `field` on a bad shape or value."""

def default_settings() -> dict[str, Any]:
    """The solver's default settings."""

def plan_wound(wound: Union[Mapping[str, Any], str, os.PathLike[str]],
               settings: Optional[Mapping[str, Any]] = ...) -> WoundPlan:
    """Plans every throw of a wound (dict in the needle-plan JSON schema, JSON text or a path)."""

def plan_throw(entry: Pose, exit: Pose, *, needle: Optional[Mapping[str, float]] = ...,
               gamma: Union[None, float, Mapping[str, float]] = ..., grip_length: float = ...,
               safety_margin: float = ..., entry_tolerance: Optional[Sequence[float]] = ...,
               exit_tolerance: float = ..., exit_orientation_tolerance: Optional[float] = ...,
               settings: Optional[Mapping[str, Any]] = ...) -> ThrowPlan:
    """Plans one throw from entry to exit (tip poses)."""

def replan_from(plan: ThrowPlan, step: int, measured: Pose,
                settings: Optional[Mapping[str, Any]] = ...) -> ThrowPlan:
    """Re-plans the rest of a throw from a measured tip pose at `step`."""
