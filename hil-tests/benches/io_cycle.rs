//! IO-cycle-rate bench: the driver's real-time cycle (`board::rt::RtController` on a
//! `board::port::Port` over `UdpTransport`, pipelined reads) over UDP loopback against 4
//! simulated QLA boards (`mts_sim::boards`, library-compatible UDP server, lockstep clock), for
//! each real-time protocol: sequential read/write (srw), sequential read + broadcast write
//! (srbw), broadcast query + hub read + broadcast write (bqrw). Reports sustained cycle rate and
//! p50/p99/max cycle time.
//!
//! `cargo bench -p hil-tests --bench io_cycle` (10 s per protocol; `IO_BENCH_SECS=N` to change).

use dvrk_driver::board::rt::RtProtocol;
use hil_tests::host::{self, SimRig};
use mts_sim::boards::{BoardKind, ClockMode, Topology};
use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

fn main() {
    let secs: f64 = std::env::var("IO_BENCH_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    println!(
        "io_cycle: driver <-> 4 simulated QLA boards over UDP loopback, {secs} s per protocol"
    );
    println!(
        "{:<6} {:>10} {:>10} {:>10} {:>10} {:>10} {:>8}",
        "proto", "cycles", "rate_hz", "p50_us", "p99_us", "max_us", "errors"
    );
    for proto in ["srw", "srbw", "bqrw"] {
        if filter.as_deref().is_some_and(|f| !proto.contains(f)) {
            continue;
        }
        run(proto, Duration::from_secs_f64(secs));
    }
}

fn run(proto: &str, dur: Duration) {
    let ids = [0u8, 1, 2, 3];
    let rig = host::rig(&ids, BoardKind::Qla, Topology::EthernetOnly);
    let s = SimRig::library(
        rig,
        ClockMode::Lockstep {
            period: Duration::from_micros(100),
        },
        Ipv4Addr::new(127, 0, 0, 100),
        0,
    );
    let mut port = s.port();
    let found = host::discover(&mut port, 3, None).expect("discovery");
    port.set_timeout(Duration::from_millis(20));
    let protocol: RtProtocol = proto.parse().expect("protocol");
    let mut rt = host::controller(&found, protocol).expect("controller");
    let mut times: Vec<u32> = Vec::with_capacity(4_000_000);
    let mut errors = 0u64;
    let start = Instant::now();
    while start.elapsed() < dur && times.len() < times.capacity() {
        let t0 = Instant::now();
        host::command_all(&mut rt, |_| 0x8000, false);
        if rt.cycle(&mut port).is_err() {
            errors += 1;
        }
        times.push(t0.elapsed().as_nanos().min(u32::MAX as u128) as u32);
    }
    let total = start.elapsed().as_secs_f64();
    let n = times.len();
    times.sort_unstable();
    let pct = |p: f64| times[((n as f64 - 1.0) * p).round() as usize] as f64 / 1000.0;
    println!(
        "{:<6} {:>10} {:>10.0} {:>10.1} {:>10.1} {:>10.1} {:>8}",
        proto,
        n,
        n as f64 / total,
        pct(0.5),
        pct(0.99),
        pct(1.0),
        errors
    );
}
