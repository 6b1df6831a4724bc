//! The arms a server drives: simulated PSMs started in-process (feature `sim`), or real boards
//! through a dVRK port; both through `dvrk-driver`'s arm layer (its IO loop, PID, homing,
//! kinematics), on the wall clock.
//!
//! [`SimArms::start`] builds the rig as the main job's driver lab does
//! (`mts_sim::run::driver`), with its public parts: the arms' IO files
//! (`mts_sim::run::driver::lab_arm_configs`: PSM1 s/n 28007 on boards 6/7, PSM2 s/n 27374 on boards 8/9 unless
//! `--io-config` names others), a PSM plant attached to each arm's channels, simulated Rev 9
//! QLA boards served over UDP loopback on a base address and port of the rig's own, and the
//! driver's IO loop at 1.5 kHz over a UDP transport to them; the boards' threads and the IO
//! thread ask for real-time scheduling (SCHED_FIFO, locked memory) as the main job's
//! `--real-time` does. [`open_port`] is the same driver
//! over a real port (`udp:IP`, `udpfw:IP`, `eth:IFACE`, …).

use dvrk_driver::arm::config::ConfigError;
use dvrk_driver::arm::psm::{IoPort, LoopOptions, Psm, StartError};
use dvrk_driver::arm::ArmConfig;
use dvrk_driver::board::port::Port;
use dvrk_driver::transport::{self, PortSpec};
use std::path::PathBuf;

/// Why the arms could not be started.
#[derive(Debug, thiserror::Error)]
pub enum ArmsError {
    /// An arm's configuration files.
    #[error("configuration: {0}")]
    Config(#[from] ConfigError),
    /// The driver's IO loop refused its boards or configuration.
    #[error("IO loop: {0}")]
    Start(#[from] StartError),
    /// The port could not be opened.
    #[error("port: {0}")]
    Transport(#[from] transport::Error),
    /// An arm name was given twice, or none.
    #[error("arms {0:?}: give each arm once, at least one")]
    Names(Vec<String>),
    /// The simulated arms' configuration (feature `sim`).
    #[cfg(feature = "sim")]
    #[error("simulated arms: {0}")]
    SimConfig(#[from] mts_sim::run::driver::DriverLabError),
    /// The simulated rig (feature `sim`).
    #[cfg(feature = "sim")]
    #[error("simulated rig: {0}")]
    Rig(#[from] mts_sim::boards::RigError),
    /// No loopback address was free for the simulated boards.
    #[error("no free loopback address for the simulated boards: {0}")]
    Udp(std::io::Error),
}

/// The arms of the IO files `io_configs` (sawRobotIO1394 JSON v6 or XML v4/v5; each file's
/// arm, with the kinematic, tool and PID files of the bundled dVRK `share/` copies).
///
/// # Errors
/// [`ArmsError::Config`] for a file that does not load or is not a PSM;
/// [`ArmsError::Names`] for no file.
pub fn io_file_configs(io_configs: &[PathBuf]) -> Result<Vec<ArmConfig>, ArmsError> {
    if io_configs.is_empty() {
        return Err(ArmsError::Names(Vec::new()));
    }
    let mut out = Vec::new();
    for p in io_configs {
        out.push(ArmConfig::from_io_file(p, None)?);
    }
    Ok(out)
}

/// The first `n` joints of an arm's configuration as CRTK's `configuration_js` (what a
/// [`crate::client::CrtkArm`] of that arm is given: the dVRK has no topic for it). A PSM: `n` =
/// 6 (the jaw is the `jaw/` topics').
pub fn joint_infos(cfg: &ArmConfig, n: usize) -> Vec<mts_hal::JointInfo> {
    use dvrk_driver::arm::kinematics::LinkKind;
    cfg.joints
        .iter()
        .take(n)
        .map(|j| mts_hal::JointInfo {
            name: j.name.clone(),
            kind: match j.kind {
                LinkKind::Revolute => mts_hal::JointKind::Revolute,
                LinkKind::Prismatic => mts_hal::JointKind::Prismatic,
            },
            lower: j.lower,
            upper: j.upper,
            max_velocity: j.max_velocity,
        })
        .collect()
}

/// The driver on a real port (`udp:192.168.0.100`, `udpfw:…`, `eth:IFACE`, `can:IFACE`) with
/// the arms of `configs`, on the wall clock, its IO thread asking for SCHED_FIFO and locked
/// memory (a warning says what the system refused). The arms start as the driver starts them
/// (disabled): send `enable` / `home`.
///
/// # Errors
/// [`ArmsError`] naming what failed.
pub fn open_port(spec: &str, configs: Vec<ArmConfig>) -> Result<(IoPort, Vec<Psm>), ArmsError> {
    let spec: PortSpec = spec.parse()?;
    let t = spec.open()?;
    let opts = LoopOptions {
        topology: spec.topology(),
        realtime: true,
        ..LoopOptions::wall()
    };
    let (port, arms) = IoPort::start(Port::new(t), configs, opts)?;
    if let Some(n) = port.realtime_note() {
        tracing::warn!("IO loop not real time: {n}");
    }
    Ok((port, arms))
}

#[cfg(feature = "sim")]
pub use simulated::{SimArms, SIM_IO_PERIOD_FACTOR};

#[cfg(feature = "sim")]
mod simulated {
    use super::*;
    use mts_sim::boards::{
        self, BoardConfig, ClockMode, Rig, RigConfig, ServerHandle, UdpConfig, UdpMode,
    };
    use mts_sim::plant::{attach_psm, PlantHandle, PsmPlantConfig};
    use mts_sim::run::driver::{base_address, lab_arm_configs, udp_port};
    use nalgebra::Isometry3;
    use std::net::Ipv4Addr;

    /// The IO-period safety limit of simulated arms, a multiple of the period (the dVRK's, and
    /// the `--port` path's, is 2): the simulated lab shares a 2-core machine with whatever else
    /// runs there, and with SCHED_FIFO granted the averaged period still reached 2.1x under a
    /// parallel build (the arm then faults, as a real one would). The boards' 30 ms watchdog
    /// is unchanged.
    pub const SIM_IO_PERIOD_FACTOR: f64 = 5.0;

    /// Simulated PSMs (boards with PSM physics, served over UDP loopback) behind the driver.
    /// Dropping it stops the IO loop, then the boards.
    pub struct SimArms {
        port: Option<IoPort>,
        server: Option<ServerHandle>,
        plants: Vec<PlantHandle>,
        arms: Vec<Psm>,
        base: Ipv4Addr,
    }

    impl std::fmt::Debug for SimArms {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("SimArms")
                .field("base", &self.base)
                .field("arms", &self.arms.len())
                .finish()
        }
    }

    impl SimArms {
        /// Starts the boards of `names` (`mts_sim::run::driver::lab_arm_configs`) with a PSM plant each
        /// (seeded by `seed`), and the driver's IO loop on the wall clock, on the first free
        /// loopback base address from a slot derived from `slot` (up to 64 tries).
        ///
        /// # Errors
        /// [`ArmsError`] naming what failed.
        pub fn start(
            names: &[String],
            io_configs: &[PathBuf],
            seed: u64,
            slot: usize,
        ) -> Result<Self, ArmsError> {
            let mut seen: Vec<&String> = Vec::new();
            for n in names {
                if seen.contains(&n) {
                    return Err(ArmsError::Names(names.to_vec()));
                }
                seen.push(n);
            }
            if names.is_empty() {
                return Err(ArmsError::Names(Vec::new()));
            }
            let mut cfgs = lab_arm_configs(names, io_configs)?;
            for c in &mut cfgs {
                c.safety.io_period_factor = c.safety.io_period_factor.max(SIM_IO_PERIOD_FACTOR);
            }
            let mut last = None;
            for k in 0..64 {
                let base = base_address(slot.wrapping_mul(97).wrapping_add(k * 131));
                match Self::start_at(&cfgs, seed, base) {
                    Err(ArmsError::Udp(e)) if e.kind() == std::io::ErrorKind::AddrInUse => {
                        last = Some(e);
                    }
                    other => return other,
                }
            }
            Err(ArmsError::Udp(
                last.unwrap_or_else(|| std::io::ErrorKind::AddrInUse.into()),
            ))
        }

        fn start_at(cfgs: &[ArmConfig], seed: u64, base: Ipv4Addr) -> Result<Self, ArmsError> {
            let board_cfgs = cfgs.iter().flat_map(BoardConfig::for_arm).collect();
            let mut rig = Rig::new(RigConfig::ethernet_only(board_cfgs))?;
            let mut plants = Vec::new();
            for (k, c) in cfgs.iter().enumerate() {
                let pc = PsmPlantConfig {
                    seed: seed.wrapping_mul(31).wrapping_add(k as u64),
                    ..PsmPlantConfig::default()
                };
                plants.push(attach_psm(&mut rig, c, pc)?);
            }
            let sim = boards::shared(rig, ClockMode::Wall);
            let ucfg = UdpConfig {
                base,
                port: udp_port(base),
                mode: UdpMode::LibraryCompatible,
            };
            let server = boards::serve_udp(&sim, ucfg).map_err(ArmsError::Udp)?;
            let host = dvrk_driver::transport::udp::UdpTransport::new(base, ucfg.port).map_err(
                |e| match e {
                    transport::Error::Io { source, .. } => ArmsError::Udp(source),
                    e => ArmsError::Transport(e),
                },
            )?;
            // real time, as the main job's --real-time: the boards' threads and the IO loop at
            // SCHED_FIFO and the memory locked where the system allows (root), so that a loaded
            // machine does not stretch the IO period past the driver's safety limit (2x)
            let mut notes: Vec<String> = server
                .set_realtime_priority(dvrk_driver::arm::psm::IO_THREAD_PRIORITY)
                .into_iter()
                .collect();
            let opts = LoopOptions {
                realtime: true,
                ..LoopOptions::wall()
            };
            let (port, arms) = IoPort::start(Port::new(host), cfgs.to_vec(), opts)?;
            notes.extend(port.realtime_note());
            for n in notes {
                tracing::warn!("simulated arms not real time: {n}");
            }
            Ok(Self {
                port: Some(port),
                server: Some(server),
                plants,
                arms,
                base,
            })
        }

        /// The arms, in the order of the names (each a cheap clone of the driver's arm).
        pub fn arms(&self) -> Vec<Psm> {
            self.arms.clone()
        }

        /// The boards' base address (board *n* at base + n).
        pub fn base(&self) -> Ipv4Addr {
            self.base
        }

        /// Arm `i`'s true tool tip in its base frame and true jaw angle (the plant's, not what
        /// the driver measures); `None` for no such arm.
        pub fn truth(&self, i: usize) -> Option<(Isometry3<f64>, f64)> {
            self.plants.get(i).map(|p| {
                let t = p.truth();
                (t.tip_in_base, t.jaw)
            })
        }

        /// The IO loop's clock (the arms' timestamps).
        pub fn clock(&self) -> Option<dvrk_driver::arm::psm::PortClock> {
            self.port.as_ref().map(|p| p.clock())
        }
    }

    impl Drop for SimArms {
        fn drop(&mut self) {
            if let Some(p) = self.port.take() {
                p.stop();
            }
            if let Some(s) = self.server.take() {
                s.shutdown();
            }
        }
    }
}
