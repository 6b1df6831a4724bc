//! The dVRK's own host library (jhu-cisst/mechatronics-software, "Amp1394") as a peer of the
//! simulated boards: its programs `qlacommand`, `fpgatest` and `instrument`, run as a lab runs
//! them (`-pudp:127.0.0.100`, the default protocol), against two simulated QLA boards 6 and 7
//! (PSM1's) served library-compatibly on 0.0.0.0:1394 in a private network namespace.
//!
//! The programs are not part of this repository: build them outside it
//! (`../shared/design/dvrk-peer.md`) and put their `bin/` on the PATH, or name it in
//! `MTS_DVRK_BIN`. Without them (or without root for the namespace) each test prints one line
//! saying why it skips. `MTS_PEER_STARTUPS=N` sets how many consecutive start-ups
//! `startups_find_both_boards` runs (default 3; BENCHMARKS.md records a run of 1 000).

use hil_tests::host::{self, SimRig};
use hil_tests::netns::{in_netns, ip};
use mts_sim::boards::{lock, BoardKind, ClockMode, Instrument, SharedSim, Topology};
use std::io::{BufRead, BufReader, Write};
use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const BASE: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 100);
const PORT_ARG: &str = "-pudp:127.0.0.100";
const IDS: [u8; 2] = [6, 7];
/// The last line of fpgatest's menu (its prompt has no newline).
const MENU_END: &str = "z) Check Ethernet initialization";

/// The directory holding the host library's programs: `MTS_DVRK_BIN`, else the PATH entry
/// that has `qlacommand`.
fn programs() -> Result<PathBuf, String> {
    if let Ok(d) = std::env::var("MTS_DVRK_BIN") {
        let d = PathBuf::from(d);
        return if d.join("qlacommand").is_file() {
            Ok(d)
        } else {
            Err(format!("MTS_DVRK_BIN={} has no qlacommand", d.display()))
        };
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .find(|d| d.join("qlacommand").is_file())
        .ok_or_else(|| {
            "the dVRK host library's programs (qlacommand, fpgatest, instrument) are not on the \
             PATH (build them per ../shared/design/dvrk-peer.md)"
                .to_string()
        })
}

/// Runs `f(bin, sim)` in a fresh namespace with boards 6 and 7 served as `mts-sim boards
/// --arm PSM1 --listen library` serves them (wall clock), or prints why it skips.
fn with_peer(test: &str, f: impl FnOnce(&Path, &SharedSim) + Send + 'static) {
    let bin = match programs() {
        Ok(b) => b,
        Err(why) => {
            println!("{test}: skipped: {why}");
            return;
        }
    };
    let r = in_netns(move |_| {
        // Multicast 224.0.0.100 (Ethernet status read, firmware Rev 9+) needs a route on lo.
        ip(&["route", "add", "224.0.0.0/4", "dev", "lo"]);
        let mut rig = host::rig(&IDS, BoardKind::Qla, Topology::EthernetOnly);
        if let Some(b) = rig.board_mut(7) {
            b.set_instrument(Some(Instrument::large_needle_driver()));
        }
        let s = SimRig::library(rig, ClockMode::Wall, BASE, 1394);
        f(&bin, &s.sim);
    });
    if let Err(why) = r {
        println!("{test}: skipped: {why}");
    }
}

/// Output of one program run.
struct Run {
    stdout: String,
    stderr: String,
    ok: bool,
}

fn run(bin: &Path, prog: &str, args: &[&str]) -> Run {
    let out = Command::new(bin.join(prog))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("run {prog}: {e}"));
    Run {
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        ok: out.status.success(),
    }
}

/// Lines of the host library's start-up output that mean the boards misbehaved: answers from
/// nodes that do not exist, late or duplicate packets, unreadable serial numbers.
fn complaints(text: &str) -> Vec<&str> {
    const BAD: [&str; 9] = [
        "flushed",
        "Inconsistent",
        "Unexpected tcode",
        "failed to read",
        "failed to receive",
        "only extra data",
        "Firewire bus reset",
        "found 0 boards",
        "invalid",
    ];
    text.lines()
        .filter(|l| BAD.iter().any(|b| l.contains(b)))
        .collect()
}

#[test]
fn qlacommand_relays_on_both_boards() {
    with_peer("qlacommand_relays_on_both_boards", |bin, sim| {
        let r = run(bin, "qlacommand", &[PORT_ARG, "-c", "close-relays"]);
        let all = format!("{}{}", r.stdout, r.stderr);
        assert!(r.ok, "qlacommand failed:\n{all}");
        assert!(r.stdout.contains("on 2 nodes"), "both boards found:\n{all}");
        assert!(complaints(&all).is_empty(), "start-up complaints:\n{all}");
        {
            let g = lock(sim);
            for id in IDS {
                let st = g.rig().board(id).unwrap().status();
                assert_ne!(
                    st & (1 << 16),
                    0,
                    "board {id}: relay closed (status {st:#x})"
                );
            }
        }
        let r = run(bin, "qlacommand", &[PORT_ARG, "-c", "open-relays"]);
        assert!(r.ok);
        let g = lock(sim);
        for id in IDS {
            let st = g.rig().board(id).unwrap().status();
            assert_eq!(st & (1 << 16), 0, "board {id}: relay open again");
        }
    });
}

#[test]
fn startups_find_both_boards() {
    with_peer("startups_find_both_boards", |bin, _sim| {
        let n: usize = std::env::var("MTS_PEER_STARTUPS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(3);
        let t0 = Instant::now();
        let mut bad = Vec::new();
        for k in 0..n {
            // reset-encoder-preload: a start-up and one broadcast write.
            let r = run(
                bin,
                "qlacommand",
                &[PORT_ARG, "-c", "reset-encoder-preload"],
            );
            let all = format!("{}{}", r.stdout, r.stderr);
            if !r.ok || !r.stdout.contains("on 2 nodes") || !complaints(&all).is_empty() {
                bad.push(format!("start-up {k}:\n{all}"));
            }
        }
        let dt = t0.elapsed();
        println!(
            "{n} start-ups of qlacommand: {} found both boards cleanly; {:.3} s each",
            n - bad.len(),
            dt.as_secs_f64() / n.max(1) as f64
        );
        assert!(
            bad.is_empty(),
            "{} of {n} start-ups failed:\n{}",
            bad.len(),
            bad.join("\n")
        );
    });
}

/// An interactive `fpgatest` session: send menu keys, read the output up to a marker.
struct Session {
    child: std::process::Child,
    rx: mpsc::Receiver<String>,
    seen: String,
}

impl Session {
    fn start(bin: &Path) -> Self {
        let mut child = Command::new(bin.join("fpgatest"))
            .arg(PORT_ARG)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start fpgatest");
        let (tx, rx) = mpsc::channel();
        for pipe in [
            Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
            Box::new(child.stderr.take().unwrap()),
        ] {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        Self {
            child,
            rx,
            seen: String::new(),
        }
    }
    /// Reads lines until one contains `marker`; returns everything read since the last call.
    fn until(&mut self, marker: &str, timeout: Duration) -> String {
        let end = Instant::now() + timeout;
        let mut got = String::new();
        while Instant::now() < end {
            match self.rx.recv_timeout(Duration::from_millis(100)) {
                Ok(l) => {
                    got.push_str(&l);
                    got.push('\n');
                    if l.contains(marker) {
                        self.seen.push_str(&got);
                        return got;
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        self.seen.push_str(&got);
        panic!(
            "fpgatest: no {marker:?} within {timeout:?}; output so far:\n{}",
            self.seen
        );
    }
    fn key(&mut self, k: &str) {
        let stdin = self.child.stdin.as_mut().unwrap();
        stdin.write_all(k.as_bytes()).unwrap();
        stdin.flush().unwrap();
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// "Times (us), 1000 iterations: mean = 27.31, ..." → the mean.
fn mean_us(text: &str, what: &str) -> f64 {
    let at = text
        .find(what)
        .unwrap_or_else(|| panic!("no {what:?} in\n{text}"));
    let rest = &text[at..];
    let m = rest.find("mean = ").expect("mean");
    rest[m + 7..]
        .split(',')
        .next()
        .and_then(|v| v.trim().parse().ok())
        .expect("mean value")
}

#[test]
fn fpgatest_timing_power_and_loops() {
    with_peer("fpgatest_timing_power_and_loops", |bin, sim| {
        let mut s = Session::start(bin);
        let boot = s.until(MENU_END, Duration::from_secs(10));
        assert!(boot.contains("Found Ethernet board: 6"), "{boot}");
        assert!(boot.contains("Found Ethernet board: 7"), "{boot}");
        assert!(complaints(&boot).is_empty(), "start-up complaints:\n{boot}");

        // Timing: 1000 quadlet reads and 1000 quadlet writes.
        s.key("t");
        let t = s.until(MENU_END, Duration::from_secs(30));
        let read_us = mean_us(&t, "quadlet read time");
        let write_us = mean_us(&t, "quadlet write time");
        println!("fpgatest timing over loopback UDP: quadlet read {read_us:.1} µs, write {write_us:.1} µs (mean of 1000)");
        assert!(read_us > 0.0 && read_us < 5_000.0, "{t}");
        assert!(!t.contains("mismatch"), "{t}");

        // Power and relay on, then off (quadlet writes to the status register of board 6).
        s.key("1");
        s.until(MENU_END, Duration::from_secs(5));
        {
            let g = lock(sim);
            let b = g.rig().board(6).unwrap();
            assert!(b.power_enabled(), "power on");
            assert_ne!(b.status() & (1 << 16), 0, "relay closed");
        }
        s.key("1");
        s.until(MENU_END, Duration::from_secs(5));
        assert!(
            !lock(sim).rig().board(6).unwrap().power_enabled(),
            "power off"
        );

        // The real-time write of every board with the port's default protocol (broadcast
        // write to node 63, address 0): power, relay, amplifier enables and currents.
        s.key("a");
        let a = s.until(MENU_END, Duration::from_secs(5));
        assert!(a.contains("Protocol"), "{a}");
        std::thread::sleep(Duration::from_millis(100));
        {
            let g = lock(sim);
            for id in IDS {
                let b = g.rig().board(id).unwrap();
                assert!(
                    b.power_enabled(),
                    "board {id}: power from the real-time write\n{a}"
                );
                assert_ne!(b.status() & (1 << 16), 0, "board {id}: relay");
                for axis in 0..4 {
                    let want = 0x8000 + 16 * id as u16 + axis as u16;
                    assert_eq!(b.dac(axis), Some(want), "board {id} axis {axis}: current");
                }
            }
        }

        // Read/write loops: 10 000 quadlet writes + read-backs of an encoder preload, 10 000
        // quadlet reads of the hardware version.
        s.key("d");
        let d = s.until("end write_data", Duration::from_secs(60));
        assert!(
            d.contains(
                "Success = 10000, write failures = 0, read failures = 0, compare failures = 0"
            ),
            "{d}"
        );
        s.key("c");
        let c = s.until("Success = 10000", Duration::from_secs(60));
        assert!(c.contains("read failures = 0, compare failures = 0"), "{c}");
        s.key("0");
    });
}

#[test]
fn instrument_reads_the_tool_chip() {
    with_peer("instrument_reads_the_tool_chip", |bin, _sim| {
        let dir = std::env::temp_dir().join(hil_tests::netns::unique_name("mts-instrument"));
        std::fs::create_dir_all(&dir).unwrap();
        let out = Command::new(bin.join("instrument"))
            .args([PORT_ARG, "7"])
            .current_dir(&dir)
            .output()
            .expect("run instrument");
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(out.status.success(), "instrument failed:\n{text}");
        let mem = std::fs::read(dir.join("instrument.txt")).expect("instrument.txt");
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(mem.len(), 2048);
        assert_eq!(&mem[0x80..0x83], b"997");
        assert_eq!(
            u32::from_be_bytes(mem[0xA4..0xA8].try_into().unwrap()),
            400_006
        );
        assert!(mem[0x160..].starts_with(b"LARGE NEEDLE DRIVER"));
    });
}
