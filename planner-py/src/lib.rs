//! `needle_planner._native`: the PyO3 extension module behind the `needle_planner` Python
//! package (`planner-py/python/needle_planner/`).
//!
//! It exposes the Rust crate [`needle_planner`] to Python with plain Python values in and
//! numpy arrays out; the Python package wraps it (numpy inputs, poses as 4×4 matrices or
//! position + quaternion, the exception classes). Users import `needle_planner`, not this
//! module.
//!
//! * Frames and units are the crate's: SI (m, rad, 1/m), world frame of the caller's choice,
//!   every pose a needle **tip** pose (`x` forward tangent, `y` towards the centre of
//!   curvature, `z` the needle-plane normal). Quaternions are `[x, y, z, w]` (scalar last, as
//!   ROS and SciPy).
//! * Every solve runs with the GIL released (`Python::detach`): two Python threads plan at once.
//! * Every [`needle_planner::PlanError`] becomes a `NativePlanError(kind, field, message,
//!   throw, tried)`, which the Python package turns into its exception classes
//!   (`InvalidInput`, a `ValueError`, keeps the field name). Nothing here panics on input.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use needle_planner::output::{MultiThrowPlanJson, ThrowPlanJson};
use needle_planner::problem::{GammaSchedule, NeedleModel, PoseConstraint};
use needle_planner::{
    plan_throw as rust_plan_throw, plan_wound as rust_plan_wound, replan_from as rust_replan_from,
    verify_plan, MultiThrowPlan, NeedleSpec, PlanError, Settings, ThrowPlan, ThrowSpec, WoundSpec,
};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

pyo3::create_exception!(
    _native,
    NativePlanError,
    pyo3::exceptions::PyException,
    "A planner error: args are (kind, field, message, throw, tried); the Python package maps \
     it to its exception classes."
);

/// A 4×4 homogeneous matrix as nested rows (what Python hands over).
type Matrix4Rows = [[f64; 4]; 4];

/// What kind of error, which field (if any), which throw (if any) and what was tried.
fn describe(e: &PlanError) -> (&'static str, Option<String>, Option<usize>, Vec<String>) {
    match e {
        PlanError::InvalidInput { field, .. } => {
            ("invalid_input", Some(field.clone()), None, vec![])
        }
        PlanError::InvalidSettings { field, .. } => {
            ("invalid_settings", Some((*field).to_string()), None, vec![])
        }
        PlanError::InvalidZone { .. } => ("invalid_input", Some("zones".into()), None, vec![]),
        PlanError::DepthUnreachable { field, .. } | PlanError::BiteTooWide { field, .. } => {
            ("infeasible", Some((*field).to_string()), None, vec![])
        }
        PlanError::ObstacleCoversBite { field, throw, .. } => {
            ("infeasible", Some(field.clone()), Some(*throw), vec![])
        }
        PlanError::NotConverged { tried, .. } => ("not_converged", None, None, tried.clone()),
        PlanError::NoPlan { .. } => ("not_converged", None, None, vec![]),
        PlanError::Solver { .. } => ("solver", None, None, vec![]),
        PlanError::ThrowFailed { throw, source } => {
            let (kind, field, _, tried) = describe(source);
            (kind, field, Some(*throw), tried)
        }
        PlanError::StepOutOfRange { .. } => {
            ("step_out_of_range", Some("step".into()), None, vec![])
        }
        _ => ("plan_error", None, None, vec![]),
    }
}

/// The Python exception for a planner error.
fn plan_err(e: PlanError) -> PyErr {
    let (kind, field, throw, tried) = describe(&e);
    NativePlanError::new_err((kind, field, e.to_string(), throw, tried))
}

/// An invalid-input error naming `field`.
fn invalid(field: impl Into<String>, reason: impl Into<String>) -> PyErr {
    plan_err(PlanError::InvalidInput {
        field: field.into(),
        reason: reason.into(),
    })
}

/// An invalid-setting error naming `field` (the crate's variant holds a `&'static str`, so
/// settings unknown to the crate are reported through this one message).
fn invalid_setting(field: &str, reason: impl Into<String>) -> PyErr {
    let reason = reason.into();
    NativePlanError::new_err((
        "invalid_settings",
        Some(field.to_string()),
        format!("invalid setting `{field}`: {reason}"),
        None::<usize>,
        Vec::<String>::new(),
    ))
}

/// A rigid transform from a 4×4 homogeneous matrix (m), checked: finite, last row `0 0 0 1`,
/// a proper rotation (orthonormal within 1e-6, determinant +1).
fn isometry(field: &str, m: &Matrix4Rows) -> PyResult<Isometry3<f64>> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err(invalid(field, "the matrix holds a NaN or infinite value"));
    }
    let last = m[3];
    if last[0].abs() > 1e-9
        || last[1].abs() > 1e-9
        || last[2].abs() > 1e-9
        || (last[3] - 1.0).abs() > 1e-9
    {
        return Err(invalid(
            field,
            format!("last row {last:?} is not [0, 0, 0, 1]"),
        ));
    }
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    let orthonormal = (r.transpose() * r - Matrix3::identity()).abs().max();
    if orthonormal > 1e-6 || r.determinant() < 0.0 {
        return Err(invalid(
            field,
            format!(
                "the upper-left 3x3 block is not a rotation (|RᵀR - I| = {orthonormal:.2e}, det = {:.3})",
                r.determinant()
            ),
        ));
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[0][3], m[1][3], m[2][3]),
        rotation,
    ))
}

/// Row-major 4×4 entries of a pose.
fn matrix_rows(x: &Isometry3<f64>) -> [f64; 16] {
    let h = x.to_homogeneous();
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[4 * r + c] = h[(r, c)];
        }
    }
    out
}

/// The solver settings: the defaults with the given keys replaced; unknown keys and bad values
/// name the setting.
fn settings_from(settings: Option<&Bound<'_, PyDict>>) -> PyResult<Settings> {
    let serde_json::Value::Object(mut map) = serde_json::to_value(Settings::default())
        .map_err(|e| invalid_setting("settings", e.to_string()))?
    else {
        return Err(invalid_setting("settings", "the defaults are not a map"));
    };
    if let Some(dict) = settings {
        for (key, value) in dict.iter() {
            let key: String = key
                .extract()
                .map_err(|_| invalid_setting("settings", "every key must be a string"))?;
            if !map.contains_key(&key) {
                let mut known: Vec<&String> = map.keys().collect();
                known.sort();
                return Err(invalid_setting(
                    &key,
                    format!(
                        "no such setting (known: {})",
                        known
                            .iter()
                            .map(|k| k.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            let v: serde_json::Value =
                pythonize::depythonize(&value).map_err(|e| invalid_setting(&key, e.to_string()))?;
            map.insert(key, v);
        }
    }
    let parsed: Settings = serde_path_to_error::deserialize(serde_json::Value::Object(map))
        .map_err(|e| {
            let field = e.path().to_string();
            invalid_setting(&field, e.into_inner().to_string())
        })?;
    parsed.validate().map_err(plan_err)?;
    Ok(parsed)
}

/// A wound from a dict (the `needle-plan` JSON schema as Python values) or JSON text.
fn wound_from(wound: &Bound<'_, PyAny>) -> PyResult<WoundSpec> {
    if let Ok(text) = wound.cast::<PyString>() {
        let text = text.to_str()?;
        return WoundSpec::from_json(text).map_err(plan_err);
    }
    WoundSpec::deserialize_named(&mut pythonize::Depythonizer::from_object(wound)).map_err(plan_err)
}

/// A float from an optional keyword, checked finite.
fn float_of(field: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    let x: f64 = v
        .extract()
        .map_err(|_| invalid(field, "expected a number (SI units)"))?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(invalid(field, format!("{x} is not a finite number")))
    }
}

/// A float entry of a dict, if present.
fn dict_float(dict: &Bound<'_, PyDict>, field: &str, key: &str) -> PyResult<Option<f64>> {
    match dict.get_item(key)? {
        Some(v) if !v.is_none() => Ok(Some(float_of(&format!("{field}.{key}"), &v)?)),
        _ => Ok(None),
    }
}

/// Refuses keys of `dict` outside `allowed`, naming the key.
fn only_keys(dict: &Bound<'_, PyDict>, field: &str, allowed: &[&str]) -> PyResult<()> {
    for key in dict.keys() {
        let k: String = key.extract().unwrap_or_else(|_| "?".into());
        if !allowed.contains(&k.as_str()) {
            return Err(invalid(
                format!("{field}.{k}"),
                format!("unknown key (known: {})", allowed.join(", ")),
            ));
        }
    }
    Ok(())
}

/// The needle model: `None` = the default catalogue (10–80 mm, 1/4, 3/8, 1/2 circle);
/// `{"radius": m, "arc_fraction": f}` or `{"length": m, "arc_fraction": f}` = that needle.
fn needle_from(needle: Option<&Bound<'_, PyAny>>) -> PyResult<NeedleModel> {
    let Some(needle) = needle.filter(|n| !n.is_none()) else {
        return Ok(NeedleModel::Catalogue(Default::default()));
    };
    let dict = needle.cast::<PyDict>().map_err(|_| {
        invalid(
            "needle",
            "expected a dict with arc_fraction and radius or length",
        )
    })?;
    only_keys(dict, "needle", &["radius", "length", "arc_fraction"])?;
    let fraction = dict_float(dict, "needle", "arc_fraction")?
        .ok_or_else(|| invalid("needle.arc_fraction", "missing"))?;
    let spec = match (
        dict_float(dict, "needle", "radius")?,
        dict_float(dict, "needle", "length")?,
    ) {
        (Some(radius), None) => NeedleSpec {
            radius,
            arc_fraction: fraction,
        },
        (None, Some(length)) => NeedleSpec::from_length(length, fraction),
        _ => return Err(invalid("needle", "give exactly one of radius and length")),
    };
    Ok(NeedleModel::Fixed(spec))
}

/// The γ schedule: `None` = the crate's default (linear from 4 / chord to 0); a number =
/// linear from it to 0 (0: the needle's natural arc); `{"start", "end", "ramp_length"}` = the
/// report's monotone schedule with an end value.
fn gamma_from(gamma: Option<&Bound<'_, PyAny>>) -> PyResult<Option<GammaSchedule>> {
    let Some(gamma) = gamma.filter(|g| !g.is_none()) else {
        return Ok(None);
    };
    if let Ok(dict) = gamma.cast::<PyDict>() {
        only_keys(dict, "gamma", &["start", "end", "ramp_length"])?;
        let start =
            dict_float(dict, "gamma", "start")?.ok_or_else(|| invalid("gamma.start", "missing"))?;
        let end = dict_float(dict, "gamma", "end")?.unwrap_or(0.0);
        let ramp_length = dict_float(dict, "gamma", "ramp_length")?;
        return Ok(Some(GammaSchedule::Ramp {
            start,
            end,
            ramp_length,
        }));
    }
    let g0 = float_of("gamma", gamma)?;
    Ok(Some(if g0 == 0.0 {
        GammaSchedule::Zero
    } else {
        GammaSchedule::Linear { initial: g0 }
    }))
}

/// A `(rows.len() / cols, cols)` numpy array from row-major values.
fn array2(py: Python<'_>, values: Vec<f64>, cols: usize) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let rows = values.len() / cols.max(1);
    let a = Array2::from_shape_vec((rows, cols), values)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// One throw's plan: tip poses, the needle, the solver's statistics.
#[pyclass(name = "ThrowPlan", module = "needle_planner._native", frozen)]
pub struct PyThrowPlan {
    inner: ThrowPlan,
}

#[pymethods]
impl PyThrowPlan {
    /// Tip poses `(T+1, 4, 4)`, homogeneous, world frame, m.
    #[getter]
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let n = self.inner.poses.len();
        let data: Vec<f64> = self.inner.poses.iter().flat_map(matrix_rows).collect();
        let a = Array3::from_shape_vec((n, 4, 4), data)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// Tip positions `(T+1, 3)`, m.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = self.inner.poses.iter().map(|p| p.translation.vector);
        array2(py, p.flat_map(|v| [v.x, v.y, v.z]).collect(), 3)
    }

    /// Tip orientations `(T+1, 4)` as quaternions `[x, y, z, w]`.
    #[getter]
    fn quaternions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.inner.poses.iter().map(|p| p.rotation);
        array2(py, q.flat_map(|q| [q.i, q.j, q.k, q.w]).collect(), 4)
    }

    /// Curvature deviations `γ̄_t` `(T, 2)` (about the tip's `y` and `z`), 1/m.
    #[getter]
    fn deviations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array2(
            py,
            self.inner.deviations.iter().flatten().copied().collect(),
            2,
        )
    }

    /// The bounds `γ_t` the plan respects `(T,)`, 1/m.
    #[getter]
    fn gamma_bounds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from_vec(self.inner.gamma_bounds.clone()).into_pyarray(py)
    }

    /// Step length `Δ`, m.
    #[getter]
    fn step_length(&self) -> f64 {
        self.inner.step_length
    }

    /// Path curvature `κ`, 1/m.
    #[getter]
    fn curvature(&self) -> f64 {
        self.inner.curvature
    }

    /// Length of the tip's path, m.
    #[getter]
    fn trajectory_length(&self) -> f64 {
        self.inner.trajectory_length
    }

    /// Swept volume of the needle in tissue (the report's objective's proxy), m³.
    #[getter]
    fn swept_volume(&self) -> f64 {
        self.inner.swept_volume
    }

    /// The step of the original plan this plan starts at (non-zero after `replan_from`).
    #[getter]
    fn start_step(&self) -> usize {
        self.inner.start_step
    }

    /// Number of steps `T`.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }

    /// The needle: `{"radius": m, "arc_fraction": f, "length": m}`.
    #[getter]
    fn needle<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        needle_dict(py, &self.inner.needle)
    }

    /// How the solver ended: `"Converged"`, `"MaxIterations"`, `"Infeasible"`, `"NumericalError"`.
    #[getter]
    fn status(&self) -> String {
        format!("{:?}", self.inner.status)
    }

    /// Solver statistics: iterations, QP solves, times (s), worst violation per constraint group.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner.stats)?)
    }

    /// Why this needle, when the planner chose it from a catalogue (`None` for a given needle).
    #[getter]
    fn needle_reason(&self) -> Option<String> {
        self.inner.needle_choice.as_ref().map(|c| c.reason.clone())
    }

    /// What the planner changed from the request to find the plan (empty when none).
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.inner.notes.clone()
    }

    /// An independent check of the plan (`samples_per_step` samples of the swept needle per
    /// step): the worst violation of each constraint group, m or rad (0 when satisfied).
    #[pyo3(signature = (samples_per_step = 16))]
    fn verify<'py>(&self, py: Python<'py>, samples_per_step: usize) -> PyResult<Bound<'py, PyAny>> {
        let plan = &self.inner;
        let v = py.detach(|| verify_plan(plan, samples_per_step.max(1)));
        Ok(pythonize::pythonize(py, &v)?)
    }

    /// The plan in the `needle-plan` CLI's JSON layout (one throw of its `throws` list).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(
            py,
            &ThrowPlanJson::of(0, &self.inner),
        )?)
    }

    fn __repr__(&self) -> String {
        format!(
            "ThrowPlan(steps={}, needle={:.1} mm {}, status={:?}, length={:.2} mm)",
            self.inner.steps(),
            self.inner.needle.length() * 1e3,
            self.inner.needle.arc_fraction,
            self.inner.status,
            self.inner.trajectory_length * 1e3
        )
    }
}

fn needle_dict<'py>(py: Python<'py>, n: &NeedleSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("radius", n.radius)?;
    d.set_item("arc_fraction", n.arc_fraction)?;
    d.set_item("length", n.length())?;
    Ok(d)
}

/// Every throw of a wound, with the one needle they share.
#[pyclass(name = "WoundPlan", module = "needle_planner._native", frozen)]
pub struct PyWoundPlan {
    throws: Vec<Py<PyThrowPlan>>,
    plan: MultiThrowPlan,
}

#[pymethods]
impl PyWoundPlan {
    /// The throws' plans, in order along the wound.
    #[getter]
    fn throws(&self, py: Python<'_>) -> Vec<Py<PyThrowPlan>> {
        self.throws.iter().map(|t| t.clone_ref(py)).collect()
    }

    /// The needle every throw uses: `{"radius", "arc_fraction", "length"}` (m).
    #[getter]
    fn needle<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        needle_dict(py, &self.plan.needle)
    }

    /// Wound length along its spline, m.
    #[getter]
    fn wound_length(&self) -> f64 {
        self.plan.wound_length
    }

    /// Suture pitch, m.
    #[getter]
    fn pitch(&self) -> f64 {
        self.plan.pitch
    }

    /// Conservative thread used per throw (report §6.1), m.
    #[getter]
    fn thread_per_throw(&self) -> f64 {
        self.plan.thread_per_throw()
    }

    /// What the planner changed from the wound's description to find the plan.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.plan.notes.clone()
    }

    /// The plan in the `needle-plan` CLI's JSON layout (the same keys and values).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(
            py,
            &MultiThrowPlanJson::of(&self.plan),
        )?)
    }

    fn __len__(&self) -> usize {
        self.throws.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "WoundPlan(throws={}, needle={:.1} mm {}, wound_length={:.2} mm)",
            self.throws.len(),
            self.plan.needle.length() * 1e3,
            self.plan.needle.arc_fraction,
            self.plan.wound_length * 1e3
        )
    }
}

/// Plans every throw of a wound (a dict in the `needle-plan` JSON schema, or JSON text).
#[pyfunction]
#[pyo3(signature = (wound, settings = None))]
fn plan_wound(
    py: Python<'_>,
    wound: &Bound<'_, PyAny>,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyWoundPlan> {
    let spec = wound_from(wound)?;
    let settings = settings_from(settings)?;
    let plan = py
        .detach(|| rust_plan_wound(&spec, &settings))
        .map_err(plan_err)?;
    let throws = plan
        .throws
        .iter()
        .map(|t| Py::new(py, PyThrowPlan { inner: t.clone() }))
        .collect::<PyResult<Vec<_>>>()?;
    Ok(PyWoundPlan { throws, plan })
}

/// Plans one throw from an entry to an exit tip pose (4×4, m).
#[pyfunction]
#[pyo3(signature = (entry, exit, needle = None, gamma = None, grip_length = 0.003,
    safety_margin = 0.0005, entry_tolerance = (1e-4, 1e-2), exit_tolerance = 1e-4,
    exit_orientation_tolerance = None, settings = None))]
#[allow(clippy::too_many_arguments)]
fn plan_throw(
    py: Python<'_>,
    entry: Matrix4Rows,
    exit: Matrix4Rows,
    needle: Option<&Bound<'_, PyAny>>,
    gamma: Option<&Bound<'_, PyAny>>,
    grip_length: f64,
    safety_margin: f64,
    entry_tolerance: Option<(f64, f64)>,
    exit_tolerance: f64,
    exit_orientation_tolerance: Option<f64>,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyThrowPlan> {
    let mut spec = ThrowSpec::new(isometry("entry", &entry)?, isometry("exit", &exit)?);
    spec.needle = needle_from(needle)?;
    if let Some(g) = gamma_from(gamma)? {
        spec.gamma = g;
    }
    spec.grip_length = grip_length;
    spec.safety_margin = safety_margin;
    spec.entry_constraint = match entry_tolerance {
        Some((position_tolerance, orientation_tolerance)) => PoseConstraint::Pose {
            position_tolerance,
            orientation_tolerance,
        },
        None => PoseConstraint::Fixed,
    };
    spec.exit_constraint = match exit_orientation_tolerance {
        Some(orientation_tolerance) => PoseConstraint::Pose {
            position_tolerance: exit_tolerance,
            orientation_tolerance,
        },
        None => PoseConstraint::Position {
            tolerance: exit_tolerance,
        },
    };
    let settings = settings_from(settings)?;
    let inner = py
        .detach(|| rust_plan_throw(&spec, &settings))
        .map_err(plan_err)?;
    Ok(PyThrowPlan { inner })
}

/// Re-plans the rest of a throw from a measured tip pose (4×4, m) at `step`.
#[pyfunction]
#[pyo3(signature = (plan, step, measured, settings = None))]
fn replan_from(
    py: Python<'_>,
    plan: &PyThrowPlan,
    step: usize,
    measured: Matrix4Rows,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyThrowPlan> {
    let measured = isometry("measured", &measured)?;
    let settings = settings_from(settings)?;
    let original = &plan.inner;
    let inner = py
        .detach(|| rust_replan_from(original, step, &measured, &settings))
        .map_err(plan_err)?;
    Ok(PyThrowPlan { inner })
}

/// The default solver settings as a dict (the keys `settings=` takes).
#[pyfunction]
fn default_settings(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    Ok(pythonize::pythonize(py, &Settings::default())?)
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(plan_wound, m)?)?;
    m.add_function(wrap_pyfunction!(plan_throw, m)?)?;
    m.add_function(wrap_pyfunction!(replan_from, m)?)?;
    m.add_function(wrap_pyfunction!(default_settings, m)?)?;
    m.add_class::<PyThrowPlan>()?;
    m.add_class::<PyWoundPlan>()?;
    m.add("NativePlanError", m.py().get_type::<NativePlanError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
