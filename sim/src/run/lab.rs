//! [`LabInputs`]: everything the runner hands the state machine, in one typed struct, and the
//! one place a task is built from it ([`LabInputs::start`]).
//!
//! Each value is on the documented list [`HANDED`] (rendered in the module docs of
//! [`crate::run`]) with its real-lab counterpart and its kind: an observation the lab makes with
//! its instruments (estimated, never copied from the world), a specification from a drawing or
//! a data sheet, or a choice of the operator or the surgeon. [`LabInputs::audit`] records the
//! values handed in a trial, with the world's truth beside them, for the checks in the tests:
//! every value the runner sets is on the list, and no observation equals the world's truth.

use crate::render::SimStereoCamera;
use mts_fsm::{
    Manipulator, NeedlePerception, SurgeonInput, SutureTask, TaskConfig, TaskError, ThrowPlanner,
};
use mts_hal::{Clock, HalError, StereoCalibration, StereoCamera};
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What kind of value the runner hands over, and so how a lab comes by it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Kind {
    /// Measured or estimated by the lab with its instruments: never equal to the world's truth.
    Observation,
    /// From a drawing, a data sheet or a protocol: the world is built from the same number.
    Specification,
    /// Chosen by the operator or the surgeon (or a tuning of the stack).
    Choice,
    /// A running connection to the lab's hardware (arms, cameras, clock).
    Device,
}

/// One row of the list of values handed to the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Handed {
    /// The value: a field of [`LabInputs`], or a path inside [`LabInputs::config`]
    /// (`config.a.b`).
    pub path: &'static str,
    /// Its kind.
    pub kind: Kind,
    /// Where it comes from in a real lab.
    pub counterpart: &'static str,
}

/// Every value the runner hands the state machine (see the module docs of [`crate::run`], which
/// show the same list). A [`TaskConfig`] field not on it keeps its default.
pub const HANDED: &[Handed] = &[
    Handed {
        path: "arms",
        kind: Kind::Device,
        counterpart: "the two PSMs through the dVRK driver (ideal arms: the HAL's ideal arm); \
                      measured joint and Cartesian state, jaw angle and effort",
    },
    Handed {
        path: "camera",
        kind: Kind::Device,
        counterpart: "the stereo pair: 30 fps frames delivered a frame late, stamped with their \
                      exposure time, reporting the calibration below",
    },
    Handed {
        path: "camera.calibration",
        kind: Kind::Observation,
        counterpart: "OpenCV stereo calibration from 20 checkerboard views (run::calibration)",
    },
    Handed {
        path: "camera.calibration.registrations",
        kind: Kind::Observation,
        counterpart: "a bead on each jaw seen at 8 poses, triangulated, rigid fit to the arm's \
                      reported positions (run::hand_eye)",
    },
    Handed {
        path: "perception",
        kind: Kind::Choice,
        counterpart: "the needle tracker, given the camera's reported calibration",
    },
    Handed {
        path: "planner",
        kind: Kind::Choice,
        counterpart: "the throw planner (software)",
    },
    Handed {
        path: "clock",
        kind: Kind::Device,
        counterpart: "the lab's clock (the IO loop's, on the driver)",
    },
    Handed {
        path: "surgeon.wound_path",
        kind: Kind::Observation,
        counterpart: "the surgeon's clicks along the wound on both images (σ 2 px), triangulated \
                      with the estimated calibration, on the measured surface plane, smoothed by a \
                      least-squares polynomial (run::surgeon)",
    },
    Handed {
        path: "surgeon.surface_normal",
        kind: Kind::Observation,
        counterpart: "the normal of the tissue's plane around the wound, measured by aligning \
                      the two images through it (run::surgeon; the clicks' plane if that fails)",
    },
    Handed {
        path: "surgeon.width",
        kind: Kind::Choice,
        counterpart: "the surgeon's suture width",
    },
    Handed {
        path: "surgeon.depth",
        kind: Kind::Choice,
        counterpart: "the surgeon's suture depth",
    },
    Handed {
        path: "surgeon.pitch",
        kind: Kind::Choice,
        counterpart: "the surgeon's suture pitch",
    },
    Handed {
        path: "surgeon.throws",
        kind: Kind::Choice,
        counterpart: "the surgeon's number of throws (4)",
    },
    Handed {
        path: "config.needle",
        kind: Kind::Specification,
        counterpart: "the needle's data sheet (radius, arc, wire)",
    },
    Handed {
        path: "config.snap",
        kind: Kind::Specification,
        counterpart: "the SNAP's drawing (groove geometry); none for flat jaws",
    },
    Handed {
        path: "config.jaw_in_tip",
        kind: Kind::Specification,
        counterpart: "the instrument's drawing (jaw groove in the tool-tip frame)",
    },
    Handed {
        path: "config.handling.suture_grasp_s",
        kind: Kind::Specification,
        counterpart: "the protocol's loading point: the operator seats the needle in the right \
                      jaw at this arc parameter",
    },
    Handed {
        path: "config.thread.length",
        kind: Kind::Specification,
        counterpart: "the suture packet's thread length (the world's thread is as long)",
    },
    Handed {
        path: "config.handling.calibration_rounds",
        kind: Kind::Choice,
        counterpart: "the operator's number of free-space calibration hand-offs",
    },
    Handed {
        path: "config.speeds.free",
        kind: Kind::Choice,
        counterpart: "the operator's top speed",
    },
    Handed {
        path: "config.belief.registration",
        kind: Kind::Choice,
        counterpart: "the accuracy the lab states for its registration procedure (a constant \
                      of the lab, run::trial::LAB_REGISTRATION_PRIOR)",
    },
    Handed {
        path: "config.belief.kinematic",
        kind: Kind::Choice,
        counterpart: "the accuracy the lab states for its arms: here the run's kinematic error \
                      level (the σ the world draws from, not the draw); a lab takes it from its \
                      own measurement of the arms (Table 7.1)",
    },
    Handed {
        path: "config.belief.drift",
        kind: Kind::Choice,
        counterpart: "a tuning of the belief, by arm backend (run::trial::default_belief_drift)",
    },
];

/// Everything the runner hands the state machine (see the module docs): the only way the
/// runner builds a task is [`Self::start`].
pub struct LabInputs {
    /// The task's configuration: [`TaskConfig::default`] but for the `config.*` rows of
    /// [`HANDED`].
    pub config: TaskConfig,
    /// Right and left arm.
    pub arms: [Box<dyn Manipulator<Error = HalError>>; 2],
    /// The stereo camera.
    pub camera: SimStereoCamera,
    /// The throw planner.
    pub planner: Box<dyn ThrowPlanner>,
    /// The needle perception.
    pub perception: Box<dyn NeedlePerception>,
    /// The perception's own copy of the calibration (the tracker is built with it).
    pub perception_calibration: Option<StereoCalibration>,
    /// The clock.
    pub clock: Arc<dyn Clock>,
    /// The surgeon's input.
    pub surgeon: SurgeonInput,
}

/// The task the runner drives.
pub type LabTask = SutureTask<
    Box<dyn Manipulator<Error = HalError>>,
    SimStereoCamera,
    Box<dyn ThrowPlanner>,
    Box<dyn NeedlePerception>,
>;

/// The world's truth beside what was handed, for the audit's checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// The calibration the renderer draws with.
    pub rig_calibration: StereoCalibration,
    /// The true `left_camera_in_base` of each arm.
    pub left_camera_in_base: [Isometry3<f64>; 2],
    /// The wound's true centre line in the left camera frame.
    pub wound_path: Vec<Point3<f64>>,
    /// The tissue's true normal in the left camera frame.
    pub surface_normal: Vector3<f64>,
}

/// What a trial handed the state machine (see [`LabInputs::audit`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabAudit {
    /// Every leaf of the task's configuration that differs from [`TaskConfig::default`], as
    /// `config.a.b` paths, with its value.
    pub config_changes: Vec<(String, serde_json::Value)>,
    /// The calibration the camera reports.
    pub calibration: StereoCalibration,
    /// The calibration the perception was built with, if it has one.
    pub perception_calibration: Option<StereoCalibration>,
    /// The surgeon's input.
    pub surgeon: SurgeonInput,
    /// The world's truth.
    pub truth: Truth,
}

/// The leaf paths of `value` under `prefix` where it differs from `default`.
fn differing_leaves(
    prefix: &str,
    value: &serde_json::Value,
    default: &serde_json::Value,
    out: &mut Vec<(String, serde_json::Value)>,
) {
    use serde_json::Value;
    match (value, default) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, v) in a {
                let path = format!("{prefix}.{k}");
                match b.get(k) {
                    Some(d) => differing_leaves(&path, v, d, out),
                    None => out.push((path, v.clone())),
                }
            }
        }
        (a, b) if a != b => out.push((prefix.to_string(), a.clone())),
        _ => {}
    }
}

impl LabInputs {
    /// The record of what is handed, with `truth` beside it.
    pub fn audit(&self, truth: Truth) -> LabAudit {
        let mut config_changes = Vec::new();
        match (
            serde_json::to_value(&self.config),
            serde_json::to_value(TaskConfig::default()),
        ) {
            (Ok(v), Ok(d)) => differing_leaves("config", &v, &d, &mut config_changes),
            // not expected (plain data); an audit that cannot compare says so as a change
            _ => config_changes.push(("config".into(), serde_json::Value::Null)),
        }
        LabAudit {
            config_changes,
            calibration: self.camera.calibration().clone(),
            perception_calibration: self.perception_calibration.clone(),
            surgeon: self.surgeon.clone(),
            truth,
        }
    }

    /// Builds the task from these inputs and starts it on the surgeon's input.
    ///
    /// # Errors
    /// As [`SutureTask::new`] and [`SutureTask::start`].
    pub fn start(self) -> Result<LabTask, TaskError> {
        let [right, left] = self.arms;
        let mut task = SutureTask::new(
            self.config,
            right,
            left,
            self.camera,
            self.planner,
            self.perception,
            self.clock,
        )?;
        task.start(self.surgeon)?;
        Ok(task)
    }
}

/// The row of [`HANDED`] that covers `path` (the row itself or a parent of it).
pub fn documented(path: &str) -> Option<&'static Handed> {
    HANDED
        .iter()
        .filter(|h| path == h.path || path.starts_with(&format!("{}.", h.path)))
        .max_by_key(|h| h.path.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_leaves_are_found_and_matched_to_the_list() {
        let mut cfg = TaskConfig::default();
        cfg.speeds.free = 0.02;
        cfg.perception.retries += 1;
        let mut out = Vec::new();
        differing_leaves(
            "config",
            &serde_json::to_value(&cfg).unwrap(),
            &serde_json::to_value(TaskConfig::default()).unwrap(),
            &mut out,
        );
        let mut paths: Vec<&str> = out.iter().map(|(p, _)| p.as_str()).collect();
        paths.sort_unstable();
        assert_eq!(paths, ["config.perception.retries", "config.speeds.free"]);
        assert_eq!(
            documented("config.speeds.free").map(|h| h.kind),
            Some(Kind::Choice)
        );
        // a parent row covers its children; an unlisted field is not covered
        assert_eq!(
            documented("config.snap.groove_depth").map(|h| h.path),
            Some("config.snap")
        );
        assert!(documented("config.perception.retries").is_none());
    }

    #[test]
    fn the_module_docs_show_the_list() {
        let docs = include_str!("mod.rs");
        for h in HANDED {
            assert!(
                docs.contains(&format!("`{}`", h.path)),
                "{} is not in run/mod.rs",
                h.path
            );
        }
    }

    #[test]
    fn only_the_lab_inputs_build_a_task() {
        // SutureTask::new anywhere else in the sim would hand the machine something unlisted
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/src");
        let mut stack = vec![std::path::PathBuf::from(root)];
        let mut found = Vec::new();
        while let Some(dir) = stack.pop() {
            for entry in std::fs::read_dir(&dir).expect("src is readable").flatten() {
                let p = entry.path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|e| e == "rs") {
                    let text = std::fs::read_to_string(&p).expect("readable");
                    if text.contains(concat!("SutureTask", "::new")) {
                        found.push(p.display().to_string());
                    }
                }
            }
        }
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(found[0].ends_with("run/lab.rs"), "{found:?}");
    }
}
