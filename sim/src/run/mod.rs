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
//! studies of the planner and the state machine.
//!
//! ```no_run
//! use mts_sim::run::{run_trial, RunOptions};
//! let opts = RunOptions { kinematic_error: (0.0, 0.0), ..RunOptions::default() };
//! let t = run_trial(&opts, 0).expect("the simulated lab sets up");
//! println!("{} of 4 throws, {:.0} s simulated", t.throws_completed, t.sim_time);
//! ```

pub mod bridge;
pub mod cli;
pub mod driver;
pub mod paths_svg;
pub mod report;
pub mod trial;

pub use report::{write_outputs, Summary};
pub use trial::{
    run_trial, run_trial_observed, run_trials, run_trials_observed, ArmBackend, PerceptionBackend,
    PlannerBackend, RunError, RunOptions, TrialProgress, TrialResult,
};
