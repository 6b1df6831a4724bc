//! The `mts-sim boards` subcommand: serve the simulated boards of named arms until stopped.
//!
//! Board ids follow the dVRK convention (MTML 0–1, MTMR 2–3, ECM 4–5, PSM1 6–7, PSM2 8–9,
//! PSM3 10–11; two QLAs per arm, or one DQLA at the first id with `--dqla`).
//!
//! The actuators of a PSM are driven by the PSM plant ([`crate::plant::PsmPlant`]) built from
//! the arm's real dVRK IO file: `--io-config FILE` (sawRobotIO1394 JSON v6 or XML v4/v5, matched
//! to the arm by the robot name in it; its board ids are the ones served), by default the repo's
//! copy of the real file ([`ArmConfig::bundled_psm`]: PSM1 s/n 28007 on boards 6/7, PSM2 s/n
//! 27374 on boards 8/9, PSM3 the PSM1 file on boards 10/11). So the simulated PSM has the real
//! arm's scales, signs, DAC zero and current-feedback offsets and pot calibration, and a host
//! (this driver or the dVRK's own software) drives it with the very files it would use on the
//! robot. `--dqla` without a file serves the PSM1 28007 values on one DQLA board. Other arms
//! (MTMs, ECM) keep the default motor-and-inertia plant.
//! `--plant motor` serves every arm with the default plant; `--seed`, `--ideal-sensors` and
//! `--joint-offset-mrad` configure the PSM plants.
//!
//! Where the boards are served, in the dVRK's port syntax (the one `dvrk --port` and the arm
//! layer take, [`dvrk_driver::transport::PortSpec`]), repeatable: `--port udp:IP[:PORT]`
//! (Ethernet-only, board *n* at IP+n), `--port udpfw:IP[:PORT]` (the FireWire bridge: the hub
//! board at IP forwards to the others by node id), `--port eth:IFACE` / `ethfw:IFACE` (raw
//! Ethernet frames on an interface, root). Without `--port`: `udp:127.0.0.100:1394`, or what
//! the lower-level `--udp`, `--udp-port`, `--topology` and `--raw` say.

use super::{
    board_ip, serve_raw, serve_udp, shared, BoardConfig, BoardKind, ClockMode, Instrument, Rig,
    RigConfig, UdpConfig, UdpMode,
};
use crate::plant::{attach_psm, PsmPlantConfig, PSM_ACTUATORS};
use dvrk_driver::arm::ArmConfig;
use std::net::Ipv4Addr;
use std::time::Duration;

/// Arguments of `mts-sim boards`.
#[derive(Debug, Clone, clap::Args)]
pub struct BoardsArgs {
    /// Arm whose boards to serve (repeatable): PSM1, PSM2, PSM3, MTML, MTMR, ECM.
    #[arg(long = "arm", required = true)]
    pub arms: Vec<String>,
    /// Where to serve, in the dVRK's port syntax (repeatable): `udp:IP[:PORT]`,
    /// `udpfw:IP[:PORT]`, `eth:IFACE`, `ethfw:IFACE`; one topology for all. Overrides `--udp`,
    /// `--udp-port`, `--topology` and `--raw`.
    #[arg(long = "port")]
    pub ports: Vec<String>,
    /// Base IP address (board b answers at base + b).
    #[arg(long = "udp", default_value = "127.0.0.100")]
    pub udp: Ipv4Addr,
    /// UDP port.
    #[arg(long = "udp-port", default_value_t = 1394)]
    pub udp_port: u16,
    /// `library`: wildcard socket with broadcast + multicast (what the dVRK host library needs);
    /// `per-board`: one unicast socket per board address.
    #[arg(long, default_value = "library", value_parser = ["library", "per-board"])]
    pub listen: String,
    /// Topology: `ethernet-only` (FPGA V3, node = board id) or `bridge` (hub + FireWire, V2).
    #[arg(long, default_value = "ethernet-only", value_parser = ["ethernet-only", "bridge"])]
    pub topology: String,
    /// One DQLA board per arm instead of two QLAs.
    #[arg(long)]
    pub dqla: bool,
    /// Also serve raw Ethernet frames on this interface (AF_PACKET, needs root).
    #[arg(long)]
    pub raw: Option<String>,
    /// `wall` clock, or `lockstep` (virtual time advances one period per real-time write cycle).
    #[arg(long, default_value = "wall", value_parser = ["wall", "lockstep"])]
    pub clock: String,
    /// Control period of the lockstep clock, µs.
    #[arg(long, default_value_t = 667)]
    pub period_us: u64,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Plant behind the actuators of PSMs: `psm` (arm physics) or `motor` (the default
    /// motor-and-inertia plant, as for the other arms).
    #[arg(long, default_value = "psm", value_parser = ["psm", "motor"])]
    pub plant: String,
    /// Seed of the PSM plants' noise (arm k uses seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// PSM plants without pot offset and noise.
    #[arg(long)]
    pub ideal_sensors: bool,
    /// Kinematic error of the PSM plants: offset added to the true yaw and pitch joints, mrad.
    #[arg(long, default_value_t = 0.0)]
    pub joint_offset_mrad: f64,
    /// IO file of a PSM (sawRobotIO1394 JSON v6 or XML v4/v5), matched to an `--arm` by the robot
    /// name in it (repeatable); default: the repo's copy of the real arm's file.
    #[arg(long = "io-config")]
    pub io_configs: Vec<std::path::PathBuf>,
}

/// Where `mts-sim boards` serves: UDP base address and port, raw Ethernet interface, topology.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Serving {
    /// UDP base address and port (`None`: no UDP, only raw Ethernet).
    pub udp: Option<(Ipv4Addr, u16)>,
    /// Raw Ethernet interface.
    pub raw: Option<String>,
    /// The FireWire bridge (`udpfw`/`ethfw`, `--topology bridge`) instead of Ethernet-only.
    pub bridge: bool,
}

/// Where to serve, from `--port` specs (the dVRK's syntax) or, without any, the lower-level
/// options.
///
/// # Errors
/// A spec that does not parse, CAN (`can:` is served in-process only), two UDP or two raw
/// ports, or specs of both topologies.
pub fn serving(args: &BoardsArgs) -> anyhow::Result<Serving> {
    use dvrk_driver::transport::{PortKind, PortSpec};
    if args.ports.is_empty() {
        return Ok(Serving {
            udp: Some((args.udp, args.udp_port)),
            raw: args.raw.clone(),
            bridge: args.topology == "bridge",
        });
    }
    let mut out = Serving {
        udp: None,
        raw: None,
        bridge: false,
    };
    let mut bridge = None;
    for p in &args.ports {
        let spec: PortSpec = p.parse().map_err(|e| {
            anyhow::anyhow!("--port {p:?}: {e} (the UDP port number is --udp-port)")
        })?;
        let is_bridge = matches!(spec.kind, PortKind::UdpBridge | PortKind::EthBridge);
        if bridge.is_some_and(|b| b != is_bridge) {
            anyhow::bail!("--port {p}: one rig has one topology (Ethernet-only or the bridge)");
        }
        bridge = Some(is_bridge);
        match spec.kind {
            PortKind::Udp | PortKind::UdpBridge => {
                anyhow::ensure!(out.udp.is_none(), "--port {p}: a second UDP port");
                let (ip, port) = match spec.address.split_once(':') {
                    Some((ip, port)) => (ip, port.parse::<u16>()?),
                    None => (spec.address.as_str(), 1394),
                };
                out.udp = Some((ip.parse()?, port));
            }
            PortKind::Eth | PortKind::EthBridge => {
                anyhow::ensure!(out.raw.is_none(), "--port {p}: a second raw Ethernet port");
                out.raw = Some(spec.address.clone());
            }
            PortKind::Can => anyhow::bail!(
                "--port {p}: CAN FD boards are served in-process only (the in-memory bus; \
                 this machine's kernel has no AF_CAN to serve on)"
            ),
        }
    }
    out.bridge = bridge.unwrap_or(false);
    Ok(out)
}

/// Whether `name` is a PSM.
fn is_psm(name: &str) -> bool {
    name.to_ascii_uppercase().starts_with("PSM")
}

/// The configuration of every PSM in `arms` (see the module docs): from the IO file of
/// `io_configs` naming it, else the bundled real file (or, with `dqla`, the PSM1 28007 values on
/// one DQLA board at the arm's first id).
///
/// # Errors
/// A file that does not load, is not a PSM, or matches no `--arm`; an unknown arm name.
pub fn psm_configs(
    arms: &[String],
    dqla: bool,
    io_configs: &[std::path::PathBuf],
) -> anyhow::Result<Vec<ArmConfig>> {
    use dvrk_driver::config::io::IoConfig;
    let mut files = Vec::new();
    for p in io_configs {
        let io = IoConfig::from_file(p)?;
        let hit = arms
            .iter()
            .any(|a| is_psm(a) && io.robot(Some(a)).is_some());
        anyhow::ensure!(
            hit,
            "{}: its robots ({}) match no PSM of --arm",
            p.display(),
            io.robots
                .iter()
                .map(|r| r.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        files.push((p, io));
    }
    let mut out = Vec::new();
    for a in arms.iter().filter(|a| is_psm(a)) {
        let name = a.to_ascii_uppercase();
        let first = arm_first_board(&name)
            .ok_or_else(|| anyhow::anyhow!("unknown arm {a:?} (PSM1-3, MTML, MTMR, ECM)"))?;
        let cfg = match files.iter().find(|(_, io)| io.robot(Some(&name)).is_some()) {
            Some((p, _)) => ArmConfig::from_io_file(p, Some(&name))?,
            None if dqla => ArmConfig::psm_dqla(&name, first),
            None => ArmConfig::bundled_psm(&name)
                .ok_or_else(|| anyhow::anyhow!("no bundled IO file for {name}"))?,
        };
        out.push(cfg);
    }
    Ok(out)
}

/// Attaches a PSM plant built from each of `cfgs` to its boards in `rig`. Returns one line per
/// plant for the start-up banner.
///
/// # Errors
/// A PSM's boards are not in the rig.
pub fn attach_psm_plants(
    rig: &mut Rig,
    cfgs: &[ArmConfig],
    seed: u64,
    ideal_sensors: bool,
    joint_offset: f64,
) -> anyhow::Result<Vec<String>> {
    let mut lines = Vec::new();
    for (k, io) in (0u64..).zip(cfgs) {
        let mut pc = PsmPlantConfig {
            seed: seed + k,
            ..Default::default()
        };
        if ideal_sensors {
            pc.pot_offset = [0.0; PSM_ACTUATORS];
            pc.pot_noise = [0.0; PSM_ACTUATORS];
        }
        pc.joint_offsets[0] = joint_offset;
        pc.joint_offsets[1] = joint_offset;
        // start inside the IO file's and the kinematics' limits
        for (j, q) in pc.initial_joints.iter_mut().enumerate() {
            if let Some(jc) = io.joints.get(j) {
                *q = q.clamp(jc.lower, jc.upper);
            }
        }
        attach_psm(rig, io, pc)?;
        lines.push(format!(
            "{}: PSM plant on boards {:?} from {} (seed {}, {} sensors, joint offset {:.1} mrad)",
            io.name,
            io.boards.iter().map(|b| b.id).collect::<Vec<_>>(),
            io.sources.first().map_or("?", |s| s.from.as_str()),
            seed + k,
            if ideal_sensors { "ideal" } else { "noisy" },
            joint_offset * 1e3
        ));
    }
    Ok(lines)
}

/// First board id of a named arm.
pub fn arm_first_board(name: &str) -> Option<u8> {
    match name.to_ascii_uppercase().as_str() {
        "MTML" => Some(0),
        "MTMR" => Some(2),
        "ECM" => Some(4),
        "PSM1" => Some(6),
        "PSM2" => Some(8),
        "PSM3" => Some(10),
        _ => None,
    }
}

/// Board configurations for the named arms; a PSM's boards are those of its configuration in
/// `psms` when it has one there.
///
/// # Errors
/// An unknown arm name.
pub fn arm_boards(
    arms: &[String],
    dqla: bool,
    psms: &[ArmConfig],
) -> anyhow::Result<Vec<(String, BoardConfig)>> {
    let mut out = Vec::new();
    for a in arms {
        if let Some(c) = psms.iter().find(|c| c.name.eq_ignore_ascii_case(a)) {
            for b in BoardConfig::for_arm(c) {
                out.push((a.to_ascii_uppercase(), b));
            }
            continue;
        }
        let first = arm_first_board(a)
            .ok_or_else(|| anyhow::anyhow!("unknown arm {a:?} (PSM1-3, MTML, MTMR, ECM)"))?;
        if dqla {
            out.push((
                a.to_ascii_uppercase(),
                BoardConfig::new(first, BoardKind::Dqla),
            ));
        } else {
            out.push((
                a.to_ascii_uppercase(),
                BoardConfig::new(first, BoardKind::Qla),
            ));
            out.push((
                a.to_ascii_uppercase(),
                BoardConfig::new(first + 1, BoardKind::Qla),
            ));
        }
    }
    Ok(out)
}

/// Run `mts-sim boards`.
///
/// # Errors
/// Unknown arm, duplicate arm, sockets that cannot be bound.
pub fn run(args: BoardsArgs) -> anyhow::Result<()> {
    let serve = serving(&args)?;
    let psms = if args.plant == "psm" || !args.io_configs.is_empty() {
        psm_configs(&args.arms, args.dqla, &args.io_configs)?
    } else {
        Vec::new()
    };
    let named = arm_boards(&args.arms, args.dqla, &psms)?;
    let cfgs: Vec<BoardConfig> = named.iter().map(|(_, c)| *c).collect();
    let rc = if serve.bridge {
        RigConfig::bridge(cfgs)
    } else {
        RigConfig::ethernet_only(cfgs)
    };
    let mut rig = Rig::new(rc)?;
    let plants = if args.plant == "psm" {
        attach_psm_plants(
            &mut rig,
            &psms,
            args.seed,
            args.ideal_sensors,
            args.joint_offset_mrad * 1e-3,
        )?
    } else {
        Vec::new()
    };
    // A Large Needle Driver is inserted in every PSM: its DS2505 tool chip is on the arm's
    // second QLA (the DQLA with --dqla), where the dVRK IO files' `dallas_chips` look for it.
    for a in args.arms.iter().filter(|a| is_psm(a)) {
        if let Some(first) = arm_first_board(a) {
            let id = if args.dqla { first } else { first + 1 };
            if let Some(b) = rig.board_mut(id) {
                b.set_instrument(Some(Instrument::large_needle_driver()));
            }
        }
    }
    let mode = if args.clock == "lockstep" {
        ClockMode::Lockstep {
            period: Duration::from_micros(args.period_us.max(1)),
        }
    } else {
        ClockMode::Wall
    };
    let topology = rig.topology();
    let hub = rig.hub_id();
    let sim = shared(rig, mode);
    let udp_mode = if args.listen == "per-board" {
        UdpMode::PerBoard
    } else {
        UdpMode::LibraryCompatible
    };
    let server = match serve.udp {
        Some((base, port)) => Some(serve_udp(
            &sim,
            UdpConfig {
                base,
                port,
                mode: udp_mode,
            },
        )?),
        None => None,
    };
    let raw = match &serve.raw {
        Some(iface) => Some(serve_raw(&sim, iface)?),
        None => None,
    };
    println!(
        "mts-sim boards: {topology:?} topology, hub board {hub}, {:?} clock, firmware Rev 9",
        mode
    );
    for (arm, c) in &named {
        let at = match serve.udp {
            Some((base, port)) if !serve.bridge => {
                format!(" at {}:{port}", board_ip(base, c.id))
            }
            _ => String::new(),
        };
        println!(
            "  {arm:5} board {:2} {:?} ({} axes){at}",
            c.id,
            c.kind,
            c.kind.axes(),
        );
    }
    for p in &plants {
        println!("  {p}");
    }
    for (id, ep) in server.iter().chain(raw.iter()).flat_map(|s| s.endpoints()) {
        println!("  serving board {id:2}: {ep}");
    }
    for n in server.iter().flat_map(|s| s.notes()) {
        println!("  note: {n}");
    }
    use std::io::Write;
    let _ = std::io::stdout().flush();
    match args.duration_s {
        Some(s) => std::thread::sleep(Duration::from_secs_f64(s.max(0.0))),
        None => loop {
            std::thread::sleep(Duration::from_secs(3600));
        },
    }
    let stats = super::lock(&sim).rig().stats();
    println!("mts-sim boards: stopped; {stats:?}");
    if let Some(s) = server {
        s.shutdown();
    }
    if let Some(r) = raw {
        r.shutdown();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cmd {
        #[command(flatten)]
        args: BoardsArgs,
    }

    fn serving_of(extra: &[&str]) -> anyhow::Result<Serving> {
        let mut argv = vec!["boards", "--arm", "PSM1"];
        argv.extend_from_slice(extra);
        serving(&Cmd::try_parse_from(argv)?.args)
    }

    #[test]
    fn ports_in_the_dvrk_syntax_say_where_and_how_to_serve() {
        let ip = |s: &str| s.parse::<Ipv4Addr>().unwrap();
        assert_eq!(
            serving_of(&[]).unwrap(),
            Serving {
                udp: Some((ip("127.0.0.100"), 1394)),
                raw: None,
                bridge: false
            }
        );
        assert_eq!(
            serving_of(&["--port", "udpfw:10.1.2.3:2000"]).unwrap(),
            Serving {
                udp: Some((ip("10.1.2.3"), 2000)),
                raw: None,
                bridge: true
            }
        );
        assert_eq!(
            serving_of(&["--port", "eth:veth0", "--port", "udp:127.0.0.1"]).unwrap(),
            Serving {
                udp: Some((ip("127.0.0.1"), 1394)),
                raw: Some("veth0".into()),
                bridge: false
            }
        );
        assert_eq!(
            serving_of(&["--port", "ethfw:veth0"]).unwrap(),
            Serving {
                udp: None,
                raw: Some("veth0".into()),
                bridge: true
            }
        );
        for (bad, says) in [
            (vec!["--port", "1394"], "--udp-port"),
            (vec!["--port", "can:can0"], "in-process"),
            (
                vec!["--port", "udp:1.2.3.4", "--port", "ethfw:x"],
                "topology",
            ),
            (
                vec!["--port", "udp:1.2.3.4", "--port", "udp:1.2.3.5"],
                "second UDP",
            ),
        ] {
            let e = serving_of(&bad).unwrap_err().to_string();
            assert!(e.contains(says), "{bad:?}: {e}");
        }
    }
}
