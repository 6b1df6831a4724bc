//! The main job: the four-throw suturing task of the report (Tables 7.3 and 7.4) run end to end
//! in simulation.
//!
//! One trial ([`run_trial`]) builds the simulated lab — the [`crate::world`] (needle, SNAP jaws,
//! tissue phantom with a wound, thread), the [`crate::render`] stereo pair, two arms — and runs the
//! `mts-fsm` state machine on it through the HAL traits only: the task sees `mts_hal::Arm +
//! Gripper` arms, a `StereoCamera`, a `Clock`, the needle planner and the needle perception.
//! Each control period the runner steps the task, reads each arm's *true* tool-tip pose and jaw,
//! steps the world with them, and refreshes the scene the cameras render on demand. Time is a
//! virtual clock advanced by the runner (lockstep): deterministic and faster than real time.
//!
//! ## The lab's set-up, as a lab does it
//!
//! Before the task the runner sets the lab up the way a lab would, and hands the state machine
//! only what that set-up produced: the stereo pair is calibrated from 20 rendered checkerboard
//! views with OpenCV ([`calibration`]); the cameras are registered to each arm from a bead on
//! its jaw seen at 8 poses ([`hand_eye`]); the surgeon clicks the wound on both images
//! ([`surgeon`]). The camera then runs at 30 fps and delivers each frame a frame late (the
//! default `camera_latency`), stamped with its exposure time ([`crate::render::SceneFeed`]).
//! `--ideal-camera` brings back the old lab (the renderer's calibration, a drawn registration
//! error, no latency, the world's wound line) to measure what the honest camera costs.
//!
//! ## Everything the state machine is handed
//!
//! [`lab::LabInputs`] is the one door from the runner to the state machine; its values, each
//! with its real-lab counterpart (the same list as [`lab::HANDED`], checked by its tests; a
//! [`mts_fsm::TaskConfig`] field not listed keeps its default; *observations* are never equal
//! to the world's truth, which `sim/tests/lab_inputs.rs` checks on a trial's set-up):
//!
//! | value | kind | real lab |
//! |---|---|---|
//! | `arms` | device | the two PSMs through the dVRK driver (ideal arms: the HAL's ideal arm): measured joint and Cartesian state, jaw angle and effort |
//! | `camera` | device | the stereo pair: 30 fps, frames a frame late, stamped with their exposure time |
//! | `camera.calibration` | observation | OpenCV stereo calibration from 20 checkerboard views ([`calibration`]) |
//! | `camera.calibration.registrations` | observation | a bead on each jaw at 8 poses, triangulated, rigid fit to the arm's reported positions ([`hand_eye`]) |
//! | `perception` | choice | the needle tracker, built with the camera's reported calibration |
//! | `planner` | choice | the throw planner (software) |
//! | `clock` | device | the lab's clock (the IO loop's on the driver) |
//! | `surgeon.wound_path` | observation | clicks along the wound on both images (σ 2 px), triangulated with the estimated calibration, on the measured surface plane, smoothed by a least-squares polynomial ([`surgeon`]) |
//! | `surgeon.surface_normal` | observation | the normal of the tissue's plane around the wound, measured by aligning the two images through it (the clicks' plane if that fails) |
//! | `surgeon.width`, `surgeon.depth`, `surgeon.pitch`, `surgeon.throws` | choice | the surgeon's suture |
//! | `config.needle` | specification | the needle's data sheet |
//! | `config.snap` | specification | the SNAP's drawing (none for flat jaws) |
//! | `config.jaw_in_tip` | specification | the instrument's drawing |
//! | `config.handling.suture_grasp_s` | specification | the protocol's loading point of the needle in the right jaw |
//! | `config.thread.length` | specification | the suture packet's thread length (the world's thread is as long) |
//! | `config.handling.calibration_rounds` | choice | the operator's free-space calibration hand-offs |
//! | `config.speeds.free` | choice | the operator's top speed |
//! | `config.belief.registration` | choice | the accuracy the lab states for its registration ([`trial::LAB_REGISTRATION_PRIOR`]) |
//! | `config.belief.kinematic` | choice | the accuracy the lab states for its arms: **here the run's kinematic error level** (the σ the world draws from, not the draw); a lab takes it from its own measurement of the arms (Table 7.1) |
//! | `config.belief.drift` | choice | a tuning of the belief, by arm backend ([`trial::default_belief_drift`]) |
//!
//! The jaws' angles come from the PSM plant's contact physics (`crate::plant`): the world says
//! where the wire is, the plant's jaw stops on it.
//!
//! [`run_trials`] repeats trials over seeds (and over both cores), [`report`] turns the results
//! into a table laid out like Tables 7.3/7.4 with the report's figures beside ours, JSON and SVG.
//!
//! Arms: [`ArmBackend::Driver`] (the default) are two PSMs driven by `dvrk_driver::arm` over UDP
//! loopback to simulated Rev 9 QLA boards whose registers are driven by the PSM plant
//! ([`driver::DriverLab`]): power, bias from the pots, homing, PID at 1.5 kHz, inverse kinematics
//! for every streamed `servo_cp`, joint limits — the stack a lab runs, lockstep (the IO loop's
//! virtual clock is the task's clock) or in real time. [`ArmBackend::Kinematic`] are ideal
//! kinematic arms (the HAL's ideal arm: the streamed `servo_cp` set point is the pose, plus a
//! seeded tool-tip error between what the arm reports and where its tip truly is), for fast
//! studies of the planner and the state machine. [`ArmBackend::Crtk`] are the driver's arms
//! served in-process as the dVRK's CRTK topics over ROS 2, the state machine driving them
//! through CRTK clients over DDS ([`crtk`]; the world still gets the plants' truth, so the
//! server must be ours).
//!
//! ```no_run
//! use mts_sim::run::{run_trial, RunOptions};
//! let opts = RunOptions { kinematic_error: (0.0, 0.0), ..RunOptions::default() };
//! let t = run_trial(&opts, 0).expect("the simulated lab sets up");
//! println!("{} of 4 throws, {:.0} s simulated", t.throws_completed, t.sim_time);
//! ```

pub mod bridge;
pub mod calibration;
pub mod cli;
pub mod crtk;
pub mod driver;
pub mod hand_eye;
pub mod lab;
pub mod lost_frames;
pub mod paths_svg;
pub mod recording;
pub mod report;
pub mod surgeon;
pub mod trial;

pub use report::{write_outputs, Summary};

/// The name of the world's arm `i` in reports and errors: 0 is the right arm, 1 the left.
pub(crate) fn arm_name(i: usize) -> &'static str {
    if i == 0 {
        "right"
    } else {
        "left"
    }
}
pub use trial::{
    audit_trial, run_trial, run_trial_observed, run_trials, run_trials_observed, ArmBackend,
    LabRecord, PerceptionBackend, PlannerBackend, RunError, RunOptions, SetupFailure,
    TrialProgress, TrialResult, TrialRuns,
};
