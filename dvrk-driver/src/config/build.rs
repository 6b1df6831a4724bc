//! From the dVRK's files to the driver's [`ArmConfig`]: IO values from the IO model, joint
//! limits and DH from the kinematic and tool files, the tool coupling and tool-tip offset from
//! the tool file, PID gains from the PID file.
//!
//! As the dVRK does (`mtsIntuitiveResearchKitPSM`): the arm's chain is the kinematic file's
//! joints then the tool file's; the coupling is the identity on yaw, pitch and insertion and the
//! tool's 4×4 `ActuatorToJointPosition` on the four tool actuators; `measured_cp` is the chain
//! times `tooltip_offset`. When a file is not given, the copy built into this crate is used
//! ([`super::system::builtin_share`]) and [`ArmConfig::sources`] says so (`fallback: true`),
//! with a `tracing` warning at load.
//!
//! Refused by name: an MTM or ECM ("an MTM, not a PSM"), a da Vinci Si arm (dRA1 board,
//! digital potentiometers with a lookup table), an IO-only robot, a tool whose DH is not 3
//! joints, a standard-DH chain.

use super::arm::{
    ArmFile, ArmType, DhConvention, DhJoint, DhType, Generation, KinematicFile, PidFile, ToolFile,
    ToolIndex,
};
use super::io::{HardwareVersion, IoConfig, JointType, PotentiometersType};
use super::system::{self, builtin_share, Found};
use super::{FileError, Issue, Issues};
use crate::arm::config::{
    ActuatorConfig, ArmConfig, BoardRef, BoardType, ConfigError, ConfigSource, JointConfig, Linear,
    PidGains, SafetyConfig, TimingConfig,
};
use crate::arm::kinematics::{DhLink, LinkKind, PsmKinematics, PSM_JOINTS};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use std::path::{Path, PathBuf};

/// The files an arm is built from (any but the IO file may be absent: then the built-in copy
/// of the sawIntuitiveResearchKit 2.4.0 share file is used and named as a fallback).
#[derive(Debug, Clone, Copy)]
pub struct DvrkSources<'a> {
    /// The IO file's model and its name.
    pub io: (&'a IoConfig, &'a str),
    /// Which robot of the IO file (`None`: the only one).
    pub robot: Option<&'a str>,
    /// The arm file.
    pub arm: Option<(&'a ArmFile, &'a str)>,
    /// The kinematic file (`None`: the arm file's, or the built-in `kinematic/PSM.json`).
    pub kinematic: Option<(&'a KinematicFile, &'a str)>,
    /// The tool file (`None`: the built-in Large Needle Driver 400006 file).
    pub tool: Option<(&'a ToolFile, &'a str)>,
    /// The PID file (`None`: the built-in `pid/sawControllersPID-PSM.json`).
    pub pid: Option<(&'a PidFile, &'a str)>,
}

/// The tool a PSM uses when none is named: the Large Needle Driver 400006.
pub const DEFAULT_TOOL: &str = "LARGE_NEEDLE_DRIVER_400006";

/// CRTK joint names of the PSM (6 arm joints, then the jaw).
const JOINT_NAMES: [&str; 7] = [
    "outer_yaw",
    "outer_pitch",
    "outer_insertion",
    "outer_roll",
    "outer_wrist_pitch",
    "outer_wrist_yaw",
    "jaw",
];

const DEG: f64 = std::f64::consts::PI / 180.0;

/// This driver's PID gains per joint (kp, ki, kd, integral bound; N·m and rad, N and m for the
/// insertion), tuned for the simulated PSM plant: PI-D where the dVRK's PID file has PD, so that
/// gravity on the insertion (no gravity compensation on a Classic PSM) leaves no steady error.
pub const DRIVER_PID: [(f64, f64, f64, f64); 7] = [
    (60.0, 300.0, 3.0, 1.5),
    (60.0, 300.0, 3.0, 1.5),
    (1500.0, 8000.0, 60.0, 6.0),
    (1.0, 10.0, 0.015, 0.1),
    (1.0, 10.0, 0.015, 0.1),
    (1.0, 10.0, 0.015, 0.1),
    (0.8, 8.0, 0.012, 0.1),
];

impl ArmConfig {
    /// Applies a PID file's gains, replacing this driver's; `file` names it in
    /// [`ArmConfig::sources`].
    ///
    /// The dVRK runs sawControllersPID on the *actuators*: the PSM's arm code turns each
    /// joint setpoint into actuator setpoints through the tool's coupling (identity on yaw,
    /// pitch and insertion) and the PID file's entries 3–6 are the four tool disks. This driver's
    /// PID runs on the joints, so the file's actuator gains `K_a` become the joint gains
    /// `K_q = C⁻ᵀ·K_a·C⁻¹` (`q = C·a`, `τ_a = Cᵀ·τ_q`), of which the diagonal is kept: exact for
    /// the first three joints, and for the tool joints without the cross terms the dVRK's disk
    /// PID has. Likewise the dead band (`p_deadband`, a box on the actuators: `Σ_k |C_jk|·db_k`
    /// on joint j), the PID effort bound (`pid_max_output` ≥ 0 on every actuator:
    /// `Σ_k |C⁻ᵀ_jk|·max_k`) and `offset` (`C⁻ᵀ·offset`, as the feed-forward).
    /// sawControllersPID sums the error once per IO cycle, so the integral gain is
    /// `i_gain / period` and its effort is bounded by `i_gain · i_limit` (`i_limit` absent: 0,
    /// no integral, as in sawControllersPID). `p_measured_setpoint_tolerance` is read but this
    /// driver has no tracking-error check.
    ///
    /// # Errors
    /// [`ConfigError::File`] naming the field when the file does not fit the arm (one entry per
    /// joint, of the joint's type), or asks for what this driver's PID does not do: a forgetting
    /// integral (`i_forget_rate` ≠ 1 with an integral), a soft dead band (`p_deadband_outer`
    /// above `p_deadband`), a setpoint-velocity filter (`v_low_pass_cutoff` ≠ 1), a disturbance
    /// observer; [`ConfigError::Invalid`] when the arm's coupling cannot be inverted.
    pub fn apply_pid_file(&mut self, pid: &PidFile, file: &str) -> Result<(), ConfigError> {
        let mut is = self.pid_file_fits(pid);
        for (i, p) in pid.pid.iter().enumerate() {
            let mut no = |k: &str, what: &str| {
                is.push(
                    format!("pid[{i}].{k}"),
                    format!("{what}: not supported by this driver's PID"),
                )
            };
            if p.i_gain != 0.0 && p.i_limit != 0.0 && p.i_forget_rate != 1.0 {
                no("i_forget_rate", "a forgetting integral (≠ 1)");
            }
            if p.p_deadband_outer > p.p_deadband {
                no("p_deadband_outer", "a soft dead band");
            }
            if p.v_low_pass_cutoff != 1.0 {
                no("v_low_pass_cutoff", "a setpoint-velocity filter (≠ 1)");
            }
            if p.use_disturbance_observer == Some(true) {
                no("use_disturbance_observer", "a disturbance observer");
            }
        }
        if !is.is_empty() {
            return Err(ConfigError::File(FileError::Invalid {
                file: file.into(),
                issues: is,
            }));
        }
        let n = self.pid.len();
        let c = nalgebra::DMatrix::from_fn(n, n, |r, k| self.coupling[r][k]);
        let Some(c_inv) = c.clone().try_inverse() else {
            return Err(ConfigError::Invalid {
                file: file.into(),
                field: "coupling".into(),
                reason: "not invertible: the PID file's actuator gains cannot be turned into \
                         joint gains"
                    .into(),
            });
        };
        let c_inv_t = c_inv.transpose();
        // the diagonal of C⁻ᵀ·diag(g)·C⁻¹
        let joint_gain = |j: usize, g: &dyn Fn(&super::arm::PidJoint) -> f64| -> f64 {
            (0..n).map(|k| c_inv[(k, j)].powi(2) * g(&pid.pid[k])).sum()
        };
        let period = self.timing.period;
        let all_bounded = pid.pid.iter().all(|p| p.pid_max_output >= 0.0);
        let gains: Vec<PidGains> = (0..n)
            .map(|j| {
                let row = |g: &dyn Fn(&super::arm::PidJoint) -> f64| -> f64 {
                    (0..n).map(|k| c_inv_t[(j, k)].abs() * g(&pid.pid[k])).sum()
                };
                PidGains {
                    kp: joint_gain(j, &|p| p.p_gain),
                    kd: joint_gain(j, &|p| p.d_gain),
                    ki: joint_gain(j, &|p| p.i_gain) / period,
                    integral_limit: row(&|p| p.i_gain * p.i_limit),
                    deadband: (0..n)
                        .map(|k| c[(j, k)].abs() * pid.pid[k].p_deadband)
                        .sum(),
                    feed_forward: (0..n).map(|k| c_inv_t[(j, k)] * pid.pid[k].offset).sum(),
                    max_output: all_bounded.then(|| row(&|p| p.pid_max_output)),
                    velocity_filter: self.pid[j].velocity_filter,
                }
            })
            .collect();
        self.pid = gains;
        self.sources.retain(|s| s.what != "PID gains");
        self.sources.push(ConfigSource::file("PID gains", file));
        self.validate(file)
    }

    /// Whether a PID file is one for this arm: one entry per joint, each of the joint's type
    /// (an MTM's file, all revolute, does not fit a PSM's prismatic insertion).
    fn pid_file_fits(&self, pid: &PidFile) -> Issues {
        let mut is = Issues::new();
        if pid.pid.len() != self.joints.len() {
            is.push(
                "pid",
                format!(
                    "{} joints; the arm has {}",
                    pid.pid.len(),
                    self.joints.len()
                ),
            );
        }
        for (i, (p, j)) in pid.pid.iter().zip(&self.joints).enumerate() {
            let same = matches!(
                (p.kind, j.kind),
                (DhType::Revolute, LinkKind::Revolute) | (DhType::Prismatic, LinkKind::Prismatic)
            );
            if !same {
                is.push(
                    format!("pid[{i}].type"),
                    format!(
                        "{:?}, but the arm's joint {i} ({}) is {:?}",
                        p.kind, j.name, j.kind
                    ),
                );
            }
        }
        is
    }
}

fn builtin<T>(
    rel: &'static str,
    read: impl Fn(&str, &str) -> Result<T, FileError>,
) -> Result<(T, String), FileError> {
    let (text, name) = Found::Builtin(rel).read()?;
    Ok((read(&text, &name)?, name))
}

fn unsupported(file: &str, reason: impl Into<String>) -> ConfigError {
    ConfigError::File(FileError::Unsupported {
        file: file.into(),
        reason: reason.into(),
    })
}

/// Why a robot cannot be a PSM by what it is, if it cannot: its name (`MTML`, `ECM`, `SUJ`, …)
/// or, with `only_io`, because the file makes it IO-only.
pub fn not_a_psm(name: &str, only_io: bool) -> Option<String> {
    match ArmType::from_name(name) {
        Some(ArmType::Psm) if only_io => Some("an IO-only robot, not a PSM".into()),
        Some(ArmType::Psm) => None,
        Some(t) => Some(format!("{}, not a PSM", t.article())),
        None if name.to_ascii_uppercase().starts_with("SUJ") => {
            Some("a setup joint (SUJ), not a PSM".into())
        }
        None if only_io => Some("an IO-only robot, not a PSM".into()),
        None => Some(format!("robot {name:?} is not a PSM (PSM1, PSM2, PSM3)")),
    }
}

/// Why a robot of an IO file cannot be driven as a PSM here, if it cannot.
pub fn psm_refusal(io: &IoConfig, robot: Option<&str>) -> Result<usize, String> {
    let Some((ri, r)) = io.robot(robot) else {
        let names: Vec<&str> = io.robots.iter().map(|r| r.name.as_str()).collect();
        return Err(match robot {
            Some(n) => format!("no robot named {n:?} (robots: {})", names.join(", ")),
            None if names.is_empty() => "no robot (only digital IO or Dallas chips)".into(),
            None => format!(
                "{} robots ({}); name the one to use",
                names.len(),
                names.join(", ")
            ),
        });
    };
    if let Some(reason) = not_a_psm(&r.name, false) {
        return Err(reason);
    }
    let digital = r
        .potentiometers
        .as_ref()
        .is_some_and(|p| p.potentiometers_type == PotentiometersType::Digital);
    if r.hardware_version == HardwareVersion::Dra1 || digital {
        return Err(
            "a da Vinci Si arm (dRA1 board, digital potentiometers with a lookup table): \
                    not supported by this driver, which drives QLA/DQLA boards with analog pots"
                .into(),
        );
    }
    if r.only_io {
        return Err("an IO-only robot, not a PSM".into());
    }
    if r.actuators.len() != 7 {
        return Err(format!("{} actuators; a PSM has 7", r.actuators.len()));
    }
    Ok(ri)
}

fn link(j: &DhJoint) -> DhLink {
    DhLink {
        kind: match j.kind {
            DhType::Revolute => LinkKind::Revolute,
            DhType::Prismatic => LinkKind::Prismatic,
        },
        alpha: j.alpha,
        a: j.a,
        theta: j.theta,
        d: j.d,
        offset: j.offset,
        // checked by the caller
        lower: j.qmin.unwrap_or(0.0),
        upper: j.qmax.unwrap_or(0.0),
    }
}

/// A 4×4 homogeneous matrix (rigid, checked by the tool reader) as an isometry.
pub fn isometry(m: &[[f64; 4]; 4]) -> Isometry3<f64> {
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    Isometry3::from_parts(
        Translation3::new(m[0][3], m[1][3], m[2][3]),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

impl ArmConfig {
    /// Builds a PSM's configuration from the dVRK's files (see the module docs).
    ///
    /// # Errors
    /// [`ConfigError::File`] with [`FileError::Unsupported`] for an MTM, ECM, Si arm or a tool
    /// this driver cannot drive, [`FileError::Invalid`] for values that do not fit together,
    /// and [`ConfigError::Invalid`] when the result fails [`ArmConfig::validate`].
    pub fn from_dvrk(src: DvrkSources<'_>) -> Result<Self, ConfigError> {
        let (io, io_file) = src.io;
        let ri = psm_refusal(io, src.robot).map_err(|r| unsupported(io_file, r))?;
        let r = &io.robots[ri];
        let mut sources = vec![ConfigSource::file("IO", io_file)];
        if let Some((a, f)) = src.arm {
            if a.arm_type != ArmType::Psm {
                return Err(unsupported(
                    f,
                    format!("{}, not a PSM", a.arm_type.article()),
                ));
            }
            if a.generation == Generation::Si {
                return Err(unsupported(
                    f,
                    "a da Vinci Si arm (generation Si): not supported by this driver",
                ));
            }
            sources.push(ConfigSource::file("arm", f));
        }
        // kinematic
        let kin_owned;
        let (kin, kin_file) = match src.kinematic {
            Some((k, f)) => (k, f.to_string()),
            None => {
                let rel = "kinematic/PSM.json";
                if let Some((a, f)) = src.arm {
                    if builtin_share(&a.kinematic) != builtin_share(rel) {
                        return Err(unsupported(
                            f,
                            format!(
                                "kinematic file {:?} was not given and has no built-in copy (give it)",
                                a.kinematic
                            ),
                        ));
                    }
                }
                let (k, name) = builtin(rel, KinematicFile::from_str)?;
                kin_owned = k;
                (&kin_owned, name)
            }
        };
        sources.push(ConfigSource {
            what: "kinematic".into(),
            from: kin_file.clone(),
            fallback: src.kinematic.is_none(),
        });
        let tool_owned;
        let (tool, tool_file) = match src.tool {
            Some((t, f)) => (t, f.to_string()),
            None => {
                let (t, name) =
                    builtin("tool/LARGE_NEEDLE_DRIVER_400006.json", ToolFile::from_str)?;
                tool_owned = t;
                (&tool_owned, name)
            }
        };
        sources.push(ConfigSource {
            what: "tool".into(),
            from: tool_file.clone(),
            fallback: src.tool.is_none(),
        });
        let pid_owned;
        let (pid_src, pid_file) = match src.pid {
            Some((p, f)) => (p, f.to_string()),
            None => {
                let (p, name) = builtin("pid/sawControllersPID-PSM.json", PidFile::from_str)?;
                pid_owned = p;
                (&pid_owned, name)
            }
        };
        sources.push(ConfigSource {
            what: "PID".into(),
            from: pid_file.clone(),
            fallback: src.pid.is_none(),
        });
        for s in sources.iter().filter(|s| s.fallback) {
            tracing::warn!(arm = %r.name, "{} from the {} (no file given)", s.what, s.from);
        }

        // --- kinematics: arm chain + tool chain
        for (chain, f) in [(&kin.dh, &kin_file), (&tool.dh, &tool_file)] {
            if chain.convention != DhConvention::Modified {
                return Err(unsupported(
                    f,
                    "standard DH convention: the PSM kinematics here is modified DH (as the dVRK's PSM files)",
                ));
            }
        }
        if kin.dh.joints.len() != 3 {
            return Err(unsupported(
                &kin_file,
                format!(
                    "{} DH joints; a PSM's kinematic file has 3 (yaw, pitch, insertion)",
                    kin.dh.joints.len()
                ),
            ));
        }
        if tool.snake_like {
            return Err(unsupported(
                &tool_file,
                "a snake-like tool (\"snake-like\": true, 8 joints in all): not supported by this \
                 driver's PSM kinematics",
            ));
        }
        if tool.dh.joints.len() != 3 {
            return Err(unsupported(
                &tool_file,
                format!(
                    "a tool with {} DH joints; this driver's PSM kinematics takes tools of 3 (roll, wrist pitch, wrist yaw)",
                    tool.dh.joints.len()
                ),
            ));
        }
        let chain: Vec<&DhJoint> = kin.dh.joints.iter().chain(&tool.dh.joints).collect();
        for (dh, f) in [(&kin.dh, &kin_file), (&tool.dh, &tool_file)] {
            let mut is = Issues::new();
            for (i, j) in dh.joints.iter().enumerate() {
                for (k, v) in [("qmin", j.qmin), ("qmax", j.qmax)] {
                    if v.is_none() {
                        is.push(
                            format!("DH.joints[{i}].{k}"),
                            "missing: a PSM's joints need their limits",
                        );
                    }
                }
            }
            if !is.is_empty() {
                return Err(ConfigError::File(FileError::Invalid {
                    file: f.clone(),
                    issues: is,
                }));
            }
        }
        let mut links = [link(chain[0]); PSM_JOINTS];
        for (l, j) in links.iter_mut().zip(&chain) {
            *l = link(j);
        }
        let Some(jaw) = tool.jaw else {
            return Err(unsupported(
                &tool_file,
                "a tool without a jaw: this driver's PSM has a jaw joint",
            ));
        };
        let kinematics = PsmKinematics {
            links,
            tool_tip_offset: tool
                .tooltip_offset
                .as_ref()
                .map(isometry)
                .unwrap_or_else(Isometry3::identity),
            jaw_limits: (jaw.qmin, jaw.qmax),
        };

        // --- coupling: identity on the first three, the tool's 4×4 on the rest
        if tool.coupling.len() != 4 {
            return Err(ConfigError::File(FileError::Invalid {
                file: tool_file.clone(),
                issues: Issues(vec![Issue {
                    path: "coupling.ActuatorToJointPosition".into(),
                    message: format!(
                        "{}×{}; a PSM tool's coupling is 4×4",
                        tool.coupling.len(),
                        tool.coupling.len()
                    ),
                }]),
            }));
        }
        let mut coupling = vec![vec![0.0; 7]; 7];
        for (i, row) in coupling.iter_mut().enumerate().take(3) {
            row[i] = 1.0;
        }
        for (i, row) in tool.coupling.iter().enumerate() {
            coupling[3 + i][3..].copy_from_slice(row);
        }

        // --- actuators
        let mut is = Issues::new();
        let kind = match r.hardware_version {
            HardwareVersion::Dqla => BoardType::Dqla,
            _ => BoardType::Qla,
        };
        let mut boards: Vec<BoardRef> = Vec::new();
        let mut actuators = Vec::new();
        let pots = r.potentiometers.as_ref();
        for (i, a) in r.actuators.iter().enumerate() {
            let at = |k: &str| format!("robots[{ri}].actuators[{i}].{k}");
            if !boards.iter().any(|b| b.id == a.board_id) {
                boards.push(BoardRef {
                    id: a.board_id,
                    kind,
                });
            }
            let Some(p) = a.potentiometer else {
                is.push(
                    at("potentiometer"),
                    "missing: this driver biases the encoders from analog pots",
                );
                continue;
            };
            let tol = pots.and_then(|p| p.tolerances.get(i));
            if tol.is_none() {
                is.push(
                    format!("robots[{ri}].potentiometers.tolerances[{i}]"),
                    "missing: one pot tolerance per actuator (distance 0 disables the check)",
                );
            }
            let lin = |m: super::io::LinearMap| Linear {
                scale: m.scale,
                offset: m.offset,
            };
            actuators.push(ActuatorConfig {
                board: a.board_id,
                axis: a.axis_id,
                kind: match a.joint_type {
                    JointType::Revolute => LinkKind::Revolute,
                    JointType::Prismatic => LinkKind::Prismatic,
                },
                encoder: lin(a.encoder.bits_to_position),
                dac: lin(a.drive.current_to_bits),
                adc: lin(a.drive.bits_to_current),
                effort_to_current: a.drive.effort_to_current.scale,
                max_current: a.drive.maximum_current,
                pot_bits_to_volts: lin(p.bits_to_voltage),
                pot_volts_to_position: lin(p.voltage_to_position),
                pot_tolerance: tol.map_or(0.0, |t| t.distance),
                pot_latency: tol.map_or(0.0, |t| t.latency),
            });
            let want = if i == 2 {
                JointType::Prismatic
            } else {
                JointType::Revolute
            };
            if a.joint_type != want {
                is.push(
                    at("joint_type"),
                    format!("{:?}; actuator {i} of a PSM is {want:?}", a.joint_type),
                );
            }
        }
        if !is.is_empty() {
            return Err(ConfigError::File(FileError::Invalid {
                file: io_file.into(),
                issues: is,
            }));
        }

        // --- joints: limits from the DH files and the jaw
        let vmax = [
            90.0 * DEG,
            90.0 * DEG,
            0.2,
            1080.0 * DEG,
            1080.0 * DEG,
            1080.0 * DEG,
            1080.0 * DEG,
        ];
        let mut joints = Vec::with_capacity(7);
        for (i, name) in JOINT_NAMES.iter().enumerate() {
            let (kind, lower, upper) = if i < PSM_JOINTS {
                (links[i].kind, links[i].lower, links[i].upper)
            } else {
                (LinkKind::Revolute, jaw.qmin, jaw.qmax)
            };
            joints.push(JointConfig {
                name: (*name).into(),
                kind,
                lower,
                upper,
                max_velocity: vmax[i],
                max_acceleration: vmax[i],
            });
        }

        // --- PID gains (the PID file is checked against the joints once they are built)
        // The PID file is read and checked against the joints, but by default its gains are
        // not applied. They are the dVRK's PD (i_gain 0 on every joint) and a Classic PSM has no
        // gravity compensation in dVRK 2.4 (only Si arms get one, from `kinematic_gc` or
        // PSM_Si_physical.json), so under gravity the insertion sits m·g/p_gain below its
        // setpoint: 0.4 kg · 9.81 / 6000 = 0.65 mm for the simulated plant's shaft, 0.69 mm
        // measured in an earlier session (hil-tests `arm_hil` move_cp). The dVRK accepts that error; the
        // suturing job, which closes no Cartesian loop on the arm, needs sub-millimetre poses, so
        // this driver adds integral terms (DRIVER_PID). `ArmConfig::apply_pid_file` (and
        // `dvrk config show --file-pid`) uses the file's gains instead; `sources` says which
        // gains are in force.
        let pid_gains = DRIVER_PID.iter().map(|&(kp, ki, kd, il)| PidGains {
            kp,
            ki,
            kd,
            deadband: 0.0,
            integral_limit: il,
            feed_forward: 0.0,
            max_output: None,
            velocity_filter: crate::arm::config::DEFAULT_VELOCITY_FILTER,
        });
        let pid: Vec<PidGains> = pid_gains.collect();
        sources.push(ConfigSource {
            what: "PID gains".into(),
            from: "this driver's gains with integral terms (the PID file's, the dVRK's PD, are \
                   read and checked; ArmConfig::apply_pid_file applies them)"
                .into(),
            fallback: true,
        });
        let cfg = ArmConfig {
            name: r.name.clone(),
            boards,
            actuators,
            coupling,
            joints,
            pid,
            kinematics,
            homing_goal: None,
            timing: TimingConfig::default(),
            safety: SafetyConfig::default(),
            serial_number: r.serial_number.clone(),
            sources,
        };
        cfg.validate(io_file)?;
        let is = cfg.pid_file_fits(pid_src);
        if !is.is_empty() {
            return Err(ConfigError::File(FileError::Invalid {
                file: pid_file,
                issues: is,
            }));
        }
        Ok(cfg)
    }

    /// A PSM from its IO file (JSON v6 or XML v4/v5) alone; kinematic, tool (Large Needle
    /// Driver 400006) and PID come from the built-in share copies, named in
    /// [`ArmConfig::sources`] as fallbacks.
    ///
    /// # Errors
    /// As [`ArmConfig::from_dvrk`], and the IO file's read errors.
    pub fn from_io_file(path: impl AsRef<Path>, robot: Option<&str>) -> Result<Self, ConfigError> {
        let io = IoConfig::from_file(path.as_ref())?;
        let name = path.as_ref().display().to_string();
        Self::from_dvrk(DvrkSources {
            io: (&io, &name),
            robot,
            arm: None,
            kinematic: None,
            tool: None,
            pid: None,
        })
    }

    /// A PSM from IO text (either format), the rest from the built-in share copies.
    ///
    /// # Errors
    /// As [`ArmConfig::from_io_file`].
    pub fn from_io_str(text: &str, file: &str, robot: Option<&str>) -> Result<Self, ConfigError> {
        let io = IoConfig::from_str_any(text, file)?;
        Self::from_dvrk(DvrkSources {
            io: (&io, file),
            robot,
            arm: None,
            kinematic: None,
            tool: None,
            pid: None,
        })
    }

    /// Arm `arm` of a dVRK system (2.4) or console (≤ 2.3) file, its files located as the dVRK
    /// locates them ([`system::locate_arm`]); `share` are the dVRK `share/` folders to search for
    /// the kinematic, tool and PID files; `tool` names the instrument (default
    /// [`DEFAULT_TOOL`], or the arm file's `tool` when its detection is FIXED), found through
    /// the tool index.
    ///
    /// # Errors
    /// Any file's error, and the refusals of [`ArmConfig::from_dvrk`].
    pub fn from_system_file(
        path: impl AsRef<Path>,
        arm: &str,
        share: &[PathBuf],
        tool: Option<&str>,
    ) -> Result<Self, ConfigError> {
        let files = system::locate_arm(path.as_ref(), arm, share)?;
        let system_file = path.as_ref().display().to_string();
        if let Some(t) = files.arm_type {
            if t != ArmType::Psm {
                return Err(unsupported(
                    &system_file,
                    format!("{} is {}, not a PSM", files.name, t.article()),
                ));
            }
        }
        let (io_text, io_name) = files.io.read()?;
        let io = IoConfig::from_str_any(&io_text, &io_name)?;
        // what the IO file's robot is decides first (an Si arm's kinematic file is not looked for)
        psm_refusal(&io, Some(&files.name_on_io)).map_err(|r| unsupported(&io_name, r))?;
        let (arm_text, arm_name) = files.arm.read()?;
        let arm_file = ArmFile::from_str(&arm_text, &arm_name)?;
        let mut dirs: Vec<PathBuf> = Vec::new();
        if let Found::Disk(p) = &files.arm {
            if let Some(d) = p.parent() {
                dirs.push(d.to_path_buf());
            }
        }
        dirs.extend(share.iter().cloned());
        let kin_found = system::locate(&arm_file.kinematic, "kinematic file", &arm_name, &dirs)?;
        let (kin_text, kin_name) = kin_found.read()?;
        let kin = KinematicFile::from_str(&kin_text, &kin_name)?;
        let index_found = system::locate(
            arm_file
                .custom_tool_index
                .as_deref()
                .unwrap_or("tool/index.json"),
            "tool index",
            &arm_name,
            &dirs,
        )?;
        let (index_text, index_name) = index_found.read()?;
        let index = ToolIndex::from_str(&index_text, &index_name)?;
        let tool_name = tool
            .map(str::to_string)
            .or_else(|| arm_file.tool.clone())
            .unwrap_or_else(|| DEFAULT_TOOL.to_string());
        let Some(inst) = index.find(&tool_name, arm_file.generation) else {
            return Err(ConfigError::File(FileError::NotFound {
                file: index_name,
                what: "instrument",
                name: tool_name,
                looked: vec!["the tool index".into()],
            }));
        };
        let tool_rel = format!("tool/{}", inst.file);
        let tool_found = system::locate(&tool_rel, "tool file", &index_name, &dirs)?;
        let (tool_text, tool_file_name) = tool_found.read()?;
        let tool_file = ToolFile::from_str(&tool_text, &tool_file_name)?;
        let (pid_text, pid_name) = files.pid.read()?;
        let pid = PidFile::from_str(&pid_text, &pid_name)?;
        let mut cfg = Self::from_dvrk(DvrkSources {
            io: (&io, &io_name),
            robot: Some(&files.name_on_io),
            arm: Some((&arm_file, &arm_name)),
            kinematic: Some((&kin, &kin_name)),
            tool: Some((&tool_file, &tool_file_name)),
            pid: Some((&pid, &pid_name)),
        })?;
        cfg.name = files.name.clone();
        for s in &mut cfg.sources {
            s.fallback = s.from.starts_with("built-in");
        }
        cfg.sources
            .insert(0, ConfigSource::file("system", &system_file));
        Ok(cfg)
    }
}

/// The embedded PSM2 27374 IO file (2.4.0, boards 8 and 9).
pub(crate) const PSM2_27374_IO: &str =
    include_str!("../../config/dvrk/jhu-dVRK/sawRobotIO1394-PSM2-27374.json");
const PSM2_27374_IO_NAME: &str =
    "built-in copy of dvrk_config_jhu 2.4.0 jhu-dVRK/sawRobotIO1394-PSM2-27374.json";

impl ArmConfig {
    /// The real arm of the repo's copies of the dVRK's files for `name`: PSM1 → PSM1 s/n 28007
    /// (boards 6, 7), PSM2 → PSM2 s/n 27374 (boards 8, 9), PSM3 → the PSM1 28007 file on boards
    /// 10, 11 (no public PSM3 file of a QLA arm); `None` for other names. Kinematic, tool (Large
    /// Needle Driver 400006) and PID from the built-in share copies.
    pub fn bundled_psm(name: &str) -> Option<Self> {
        match name.to_ascii_uppercase().as_str() {
            "PSM1" => Some(Self::psm_default("PSM1", 6, 7)),
            "PSM2" => Self::from_io_str(PSM2_27374_IO, PSM2_27374_IO_NAME, None).ok(),
            "PSM3" => Some(Self::psm_default("PSM3", 10, 11)),
            _ => None,
        }
    }
}

/// The embedded PSM1 28007 IO file (2.4.0), the basis of [`ArmConfig::psm_default`].
pub(crate) const PSM1_28007_IO: &str =
    include_str!("../../config/dvrk/jhu-dVRK/sawRobotIO1394-PSM1-28007.json");
/// Its name in [`ArmConfig::sources`].
pub(crate) const PSM1_28007_IO_NAME: &str =
    "built-in copy of dvrk_config_jhu 2.4.0 jhu-dVRK/sawRobotIO1394-PSM1-28007.json";
