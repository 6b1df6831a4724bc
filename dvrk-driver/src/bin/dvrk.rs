//! `dvrk`: command-line access to dVRK FPGA1394/QLA boards.
//!
//! ```text
//! dvrk --port udp:169.254.0.100 scan
//! dvrk --port udp:127.0.0.100 read 0 4
//! dvrk --port eth:eth1 write 0 0x3 0x1680
//! dvrk --port udp:127.0.0.100 --pcap cap.pcap block-read 0 0 32
//! dvrk --port udp:127.0.0.100 monitor --protocol srbw
//! dvrk config check sawRobotIO1394-PSM1-28007.json PSM1-28007.json system-PSM1.json
//! dvrk config show sawRobotIO1394-PSM1-28007.xml --json
//! ```

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use dvrk_driver::board::port::{Port, PortStats};
use dvrk_driver::board::{
    self,
    rt::{BoardState, RtController, RtProtocol},
    DiscoverOptions, Discovery,
};
use dvrk_driver::transport::{pcap::PcapWriter, trace::Tracer, PortSpec, Transport};
use dvrk_driver::wire::regs;
use std::io::BufWriter;
use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(name = "dvrk", version, about = "dVRK FPGA1394/QLA board tool")]
struct Cli {
    /// transport: `udp:IP[:PORT]` | `udpfw:IP[:PORT]` (FireWire bridge) | `eth:IFACE` |
    /// `ethfw:IFACE` | `can:IFACE`
    #[arg(long, short, global = true, default_value = "udp:169.254.0.100")]
    port: String,
    /// write every packet sent and received to this pcap file
    #[arg(long, global = true)]
    pcap: Option<std::path::PathBuf>,
    /// reply timeout in milliseconds
    #[arg(long, global = true, default_value_t = 20)]
    timeout_ms: u64,
    /// log packets (tracing, RUST_LOG=dvrk_driver=debug for details)
    #[arg(long, short, global = true)]
    verbose: bool,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// discover boards: id, hardware, firmware, FPGA generation, topology
    Scan {
        /// first broadcast this base IP to the boards (register 11)
        #[arg(long)]
        assign_ip: Option<Ipv4Addr>,
    },
    /// read a quadlet register
    Read {
        /// node (board id in Ethernet-only mode; 63 = hub)
        node: String,
        /// register address (e.g. 4, 0x45)
        addr: String,
    },
    /// write a quadlet register
    Write {
        /// node
        node: String,
        /// register address
        addr: String,
        /// value
        value: String,
    },
    /// block read (default: the real-time block at 0)
    BlockRead {
        /// node
        node: String,
        /// start address
        #[arg(default_value = "0")]
        addr: String,
        /// quadlets (default: the board's real-time block size)
        quadlets: Option<usize>,
    },
    /// live per-axis view in the manner of qladisp
    Monitor {
        /// srw | srbw | bqrw
        #[arg(long, default_value = "srbw")]
        protocol: String,
        /// refresh rate, Hz
        #[arg(long, default_value_t = 20.0)]
        rate: f64,
        /// print this many plain-text snapshots instead of the terminal UI
        #[arg(long)]
        plain: Option<u32>,
        /// also send idle real-time writes (keeps the watchdog fed)
        #[arg(long)]
        write: bool,
    },
    /// the dVRK's configuration files: check them, show what was understood (no board needed)
    Config {
        #[command(subcommand)]
        cmd: ConfigCmd,
    },
}

#[derive(Subcommand, Debug)]
enum ConfigCmd {
    /// load each file (IO JSON/XML, arm, kinematic, tool, tool index, PID, system, console) and
    /// say whether this driver can drive what it describes; exit status 1 if any file fails
    Check {
        /// the files
        #[arg(required = true)]
        files: Vec<std::path::PathBuf>,
        /// a dVRK `share/` folder for files named by others (repeatable)
        #[arg(long)]
        share: Vec<std::path::PathBuf>,
    },
    /// print what was understood of an IO file, per actuator in SI (system and console files:
    /// the arm's configuration built from the files they name)
    Show {
        /// the file
        file: std::path::PathBuf,
        /// print the model as JSON with the sawRobotIO1394 v6 key names, whatever the input
        #[arg(long)]
        json: bool,
        /// the arm of a system or console file (default: its first PSM)
        #[arg(long)]
        arm: Option<String>,
        /// a dVRK `share/` folder (repeatable)
        #[arg(long)]
        share: Vec<std::path::PathBuf>,
        /// system and console files: use the arm's PID file's gains (converted from the dVRK's
        /// actuator-space PID to joint gains) instead of this driver's (see the README)
        #[arg(long)]
        file_pid: bool,
    },
}

fn run_config(cmd: &ConfigCmd) -> Result<std::process::ExitCode> {
    use dvrk_driver::arm::ArmConfig;
    use dvrk_driver::config::{self, report, Loaded};
    match cmd {
        ConfigCmd::Check { files, share } => {
            let mut failed = 0;
            for f in files {
                let c = report::check_file(f, share);
                println!("{c}");
                if !c.ok() {
                    failed += 1;
                }
            }
            println!(
                "{} files, {} loaded, {failed} failed",
                files.len(),
                files.len() - failed
            );
            Ok(if failed > 0 {
                std::process::ExitCode::FAILURE
            } else {
                std::process::ExitCode::SUCCESS
            })
        }
        ConfigCmd::Show {
            file,
            json,
            arm,
            share,
            file_pid,
        } => {
            let loaded = config::load(file)?;
            match &loaded {
                Loaded::Io(io) if *json => println!("{}", serde_json::to_string_pretty(io)?),
                Loaded::Io(io) => print!("{}", report::show_io(io)),
                Loaded::System(_) | Loaded::Console(_) => {
                    let arms: Vec<_> = match &loaded {
                        Loaded::System(s) => s.arms.clone(),
                        Loaded::Console(c) => c.arms.clone(),
                        _ => Vec::new(),
                    };
                    let name = match arm {
                        Some(a) => a.clone(),
                        None => arms
                            .iter()
                            .find(|a| a.kind.to_ascii_uppercase().starts_with("PSM"))
                            .map(|a| a.name.clone())
                            .context("no PSM in the file; name one with --arm")?,
                    };
                    let mut cfg = ArmConfig::from_system_file(file, &name, share, None)?;
                    if *file_pid {
                        let src = cfg
                            .sources
                            .iter()
                            .find(|s| s.what == "PID")
                            .context("the arm names no PID file")?
                            .from
                            .clone();
                        let text = match config::system::builtin_share(src.trim_start_matches(
                            "built-in copy of sawIntuitiveResearchKit 2.4.0 share/",
                        )) {
                            Some(t) if src.starts_with("built-in") => t.to_string(),
                            _ => std::fs::read_to_string(&src)
                                .with_context(|| format!("reading {src}"))?,
                        };
                        let pid = config::arm::PidFile::from_str(&text, &src)?;
                        cfg.apply_pid_file(&pid, &src)?;
                    }
                    if *json {
                        println!("{}", serde_json::to_string_pretty(&cfg)?);
                    } else {
                        println!(
                            "arm {} (s/n {})",
                            cfg.name,
                            cfg.serial_number.as_deref().unwrap_or("?")
                        );
                        for s in &cfg.sources {
                            println!("  {s:9}");
                        }
                        for (j, (jc, p)) in cfg.joints.iter().zip(&cfg.pid).enumerate() {
                            println!(
                                "  joint {j} {:18} [{:+.6}, {:+.6}] {}  PID p {} i {} d {}",
                                jc.name,
                                jc.lower,
                                jc.upper,
                                if jc.kind == dvrk_driver::arm::kinematics::LinkKind::Prismatic {
                                    "m  "
                                } else {
                                    "rad"
                                },
                                p.kp,
                                p.ki,
                                p.kd
                            );
                        }
                        let t = cfg.kinematics.tool_tip_offset;
                        println!(
                            "  tool tip offset: translation {:?} m, rotation {:?}",
                            t.translation.vector.as_slice(),
                            t.rotation.to_rotation_matrix().matrix().as_slice()
                        );
                    }
                }
                other => println!("{}", serde_json::to_string_pretty(&ShowAny(other))?),
            }
            Ok(std::process::ExitCode::SUCCESS)
        }
    }
}

/// Any loaded file as JSON.
struct ShowAny<'a>(&'a dvrk_driver::config::Loaded);

impl serde::Serialize for ShowAny<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use dvrk_driver::config::Loaded;
        match self.0 {
            Loaded::Io(x) => x.serialize(s),
            Loaded::Arm(x) => x.serialize(s),
            Loaded::Kinematic(x) => x.serialize(s),
            Loaded::Tool(x) => x.serialize(s),
            Loaded::ToolIndex(x) => x.serialize(s),
            Loaded::Pid(x) => x.serialize(s),
            Loaded::System(x) => x.serialize(s),
            Loaded::Console(x) => x.serialize(s),
        }
    }
}

fn num(s: &str) -> Result<u64> {
    let s = s.trim();
    let v = if let Some(h) = s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        u64::from_str_radix(h, 16)
    } else {
        s.parse()
    };
    v.with_context(|| format!("not a number: {s:?}"))
}

fn open_port(cli: &Cli) -> Result<Port<Box<dyn Transport + Send>>> {
    let spec: PortSpec = cli.port.parse()?;
    let mut t: Box<dyn Transport + Send> = spec.open()?;
    if let Some(path) = &cli.pcap {
        let f = std::fs::File::create(path).with_context(|| format!("creating {path:?}"))?;
        t = Box::new(PcapWriter::new(t, BufWriter::new(f))?);
    }
    if cli.verbose {
        t = Box::new(Tracer::new(t));
    }
    let mut p = Port::new(t);
    p.set_timeout(Duration::from_millis(cli.timeout_ms));
    Ok(p)
}

fn print_scan(d: &Discovery) {
    println!("topology: {:?}, hub board: {:?}", d.topology, d.hub_board);
    println!(
        "{:>5} {:>4} {:>6} {:>4} {:>5} {:>10}  layout",
        "board", "node", "hw", "fw", "fpga", "git"
    );
    for b in &d.boards {
        println!(
            "{:>5} {:>4} {:>6} {:>4} {:>5} {:>#10x}  {}M/{}E {:?}",
            b.board_id,
            b.node,
            format!("{:?}", b.hw),
            b.firmware,
            format!("{:?}", b.fpga),
            b.git,
            b.layout.motors,
            b.layout.encoders,
            b.layout.format
        );
    }
}

fn discover<T: Transport>(
    port: &mut Port<T>,
    spec: &PortSpec,
    assign_ip: Option<Ipv4Addr>,
) -> Result<Discovery> {
    let opts = DiscoverOptions {
        assign_ip,
        topology: spec.topology(),
        ..DiscoverOptions::default()
    };
    Ok(board::discover(port, &opts)?)
}

fn main() -> Result<std::process::ExitCode> {
    let cli = Cli::parse();
    if let Cmd::Config { cmd } = &cli.cmd {
        return run_config(cmd);
    }
    if cli.verbose {
        tracing_subscriber::fmt()
            .with_env_filter(
                tracing_subscriber::EnvFilter::try_from_default_env()
                    .unwrap_or_else(|_| "dvrk_driver=debug".into()),
            )
            .with_writer(std::io::stderr)
            .init();
    }
    let mut port = open_port(&cli)?;
    match &cli.cmd {
        Cmd::Scan { assign_ip } => {
            let d = discover(&mut port, &cli.port.parse()?, *assign_ip)?;
            print_scan(&d);
        }
        Cmd::Read { node, addr } => {
            let v = board::read_reg(&mut port, num(node)? as u8, num(addr)? as u16)?;
            println!("{v:#010x} ({v})");
        }
        Cmd::Write { node, addr, value } => {
            board::write_reg(
                &mut port,
                num(node)? as u8,
                num(addr)? as u16,
                num(value)? as u32,
            )?;
        }
        Cmd::BlockRead {
            node,
            addr,
            quadlets,
        } => {
            let node = num(node)? as u8;
            let n = match quadlets {
                Some(q) => *q,
                None => {
                    let hw = board::read_reg(&mut port, node, 4)?;
                    let fw = board::read_reg(&mut port, node, 7)?;
                    board::layout_for(node, regs::HwVersion::from_reg(hw), fw)?.read_quadlets()
                }
            };
            let mut buf = vec![0u8; 4 * n];
            board::read_block(&mut port, node, num(addr)? as u16, &mut buf)?;
            for (i, q) in buf.chunks(4).enumerate() {
                let v = u32::from_be_bytes([q[0], q[1], q[2], q[3]]);
                print!("{v:08x}{}", if i % 8 == 7 { "\n" } else { " " });
            }
            if n % 8 != 0 {
                println!();
            }
        }
        Cmd::Monitor {
            protocol,
            rate,
            plain,
            write,
        } => {
            let proto: RtProtocol = protocol.parse().map_err(anyhow::Error::msg)?;
            if !(*rate > 0.0 && rate.is_finite()) {
                bail!("rate must be positive");
            }
            let d = discover(&mut port, &cli.port.parse()?, None)?;
            let mut ctl = RtController::new(&d, proto)?;
            monitor(&mut port, &mut ctl, &d, *rate, *plain, *write)?;
        }
        Cmd::Config { .. } => unreachable!("handled before the port is opened"),
    }
    eprintln!("{}", summary(port.stats()));
    Ok(std::process::ExitCode::SUCCESS)
}

fn summary(s: &PortStats) -> String {
    format!(
        "requests {} accepted {} timeouts {} rejected {} (tl {} tcode {} node {} len {} peer {} malformed {})",
        s.requests,
        s.accepted,
        s.timeouts,
        s.rejected(),
        s.rejected_tl,
        s.rejected_tcode,
        s.rejected_node,
        s.rejected_len,
        s.rejected_peer,
        s.rejected_malformed
    )
}

fn axis_rows(st: &BoardState) -> Vec<[String; 8]> {
    (0..st.num_axes as usize)
        .map(|i| {
            let a = &st.axes[i];
            [
                format!("{}", i + 1),
                format!("{}{}", a.encoder, if a.encoder_overflow { "!" } else { "" }),
                format!("{:.0}", a.velocity),
                format!("{:04x}", a.pot),
                format!("{:04x}", a.current),
                format!("{:04x}", a.setpoint),
                format!(
                    "{}{}{}",
                    if a.amp_on { "ON" } else { "off" },
                    if a.amp_fault { " FAULT" } else { "" },
                    if a.safety_trip { " TRIP" } else { "" }
                ),
                format!(
                    "{}{}{}",
                    if a.home { "H" } else { "-" },
                    if a.pos_limit { "+" } else { "-" },
                    if a.neg_limit { "-" } else { "." }
                ),
            ]
        })
        .collect()
}

fn board_line(st: &BoardState) -> String {
    format!(
        "board {}  status {:08x}  power {}  relay {}  mv {}  watchdog {}  temp {}/{} °C  dt {:.3} ms{}",
        st.board_id,
        st.status,
        if st.power_enabled() { "on" } else { "off" },
        if st.relay_closed() { "closed" } else { "open" },
        if st.motor_voltage_good() { "good" } else { "low" },
        if st.watchdog_timeout() { "TIMEOUT" } else { "ok" },
        st.temperature[0] as f64 / 2.0,
        st.temperature[1] as f64 / 2.0,
        st.timestamp_s() * 1e3,
        if st.valid { "" } else { "  (stale)" },
    )
}

const HEADERS: [&str; 8] = [
    "axis",
    "encoder",
    "vel cnt/s",
    "pot",
    "cur",
    "dac",
    "amp",
    "H+-",
];

fn step<T: Transport>(port: &mut Port<T>, ctl: &mut RtController, write: bool) -> Option<String> {
    let r = ctl.read(port);
    if write {
        let _ = ctl.write(port);
    }
    r.err().map(|e| e.to_string())
}

fn monitor<T: Transport>(
    port: &mut Port<T>,
    ctl: &mut RtController,
    d: &Discovery,
    rate: f64,
    plain: Option<u32>,
    write: bool,
) -> Result<()> {
    let period = Duration::from_secs_f64(1.0 / rate);
    if let Some(n) = plain {
        for _ in 0..n {
            let err = step(port, ctl, write);
            for st in ctl.states() {
                println!("{}", board_line(st));
                println!("  {}", HEADERS.join("\t"));
                for r in axis_rows(st) {
                    println!("  {}", r.join("\t"));
                }
            }
            if let Some(e) = err {
                println!("error: {e}");
            }
            std::thread::sleep(period);
        }
        return Ok(());
    }
    use crossterm::event::{self, Event, KeyCode};
    use ratatui::{
        layout::{Constraint, Layout},
        style::{Modifier, Style},
        widgets::{Block, Borders, Paragraph, Row, Table},
    };
    let mut term = ratatui::init();
    let res = (|| -> Result<()> {
        let mut last_err = String::new();
        loop {
            let t0 = Instant::now();
            if let Some(e) = step(port, ctl, write) {
                last_err = e;
            }
            let states = ctl.states().to_vec();
            let stats = summary(port.stats());
            let title = format!(
                "dvrk monitor — {:?}, {:?} — q to quit",
                d.topology,
                ctl.protocol()
            );
            term.draw(|f| {
                let n = states.len();
                let mut cons = vec![Constraint::Length(1)];
                for st in &states {
                    cons.push(Constraint::Length(st.num_axes as u16 + 4));
                }
                cons.push(Constraint::Length(2));
                let areas = Layout::vertical(cons).split(f.area());
                f.render_widget(
                    Paragraph::new(title.clone())
                        .style(Style::default().add_modifier(Modifier::BOLD)),
                    areas[0],
                );
                for (k, st) in states.iter().enumerate() {
                    let rows = axis_rows(st).into_iter().map(Row::new);
                    let widths = [
                        Constraint::Length(5),
                        Constraint::Length(10),
                        Constraint::Length(10),
                        Constraint::Length(6),
                        Constraint::Length(6),
                        Constraint::Length(6),
                        Constraint::Length(14),
                        Constraint::Length(4),
                    ];
                    let table = Table::new(rows, widths)
                        .header(
                            Row::new(HEADERS).style(Style::default().add_modifier(Modifier::BOLD)),
                        )
                        .block(Block::default().borders(Borders::ALL).title(board_line(st)));
                    f.render_widget(table, areas[1 + k]);
                }
                f.render_widget(Paragraph::new(format!("{stats}\n{last_err}")), areas[n + 1]);
            })?;
            let wait = period.saturating_sub(t0.elapsed());
            if event::poll(wait)? {
                if let Event::Key(k) = event::read()? {
                    if matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) {
                        return Ok(());
                    }
                }
            }
        }
    })();
    ratatui::restore();
    res
}
