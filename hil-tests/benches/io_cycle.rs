//! IO-cycle-rate bench: the driver's `Port` over UDP loopback against 4 simulated QLA boards
//! (`mts_sim::boards`, library-compatible UDP server, lockstep clock), for each real-time
//! protocol: sequential read/write (srw), sequential read + broadcast write (srbw), broadcast
//! query + hub read + broadcast write (bqrw). Reports sustained cycle rate and p50/p99/max cycle
//! time.
//!
//! `cargo bench -p hil-tests --bench io_cycle` (10 s per protocol; `IO_BENCH_SECS=N` to change).

use dvrk_driver::transport::Dest;
use dvrk_driver::wire::rt::{BroadcastQuery, RtLayout};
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
    port.set_timeout(Duration::from_millis(20));
    let l = RtLayout::QLA;
    let cmds: Vec<_> = ids
        .iter()
        .map(|&b| host::rt_command(l, b, 0x8000, 0))
        .collect();
    let mut hub = Vec::with_capacity(8);
    let mut seq = 0u16;
    let mut times: Vec<u32> = Vec::with_capacity(4_000_000);
    let mut errors = 0u64;
    let start = Instant::now();
    while start.elapsed() < dur && times.len() < times.capacity() {
        let t0 = Instant::now();
        let ok = match proto {
            "srw" => {
                ids.iter().all(|&n| host::rt_read(&mut port, n, l).is_ok())
                    && ids
                        .iter()
                        .zip(&cmds)
                        .all(|(&n, w)| host::rt_write(&mut port, n, w).is_ok())
            }
            "srbw" => {
                ids.iter().all(|&n| host::rt_read(&mut port, n, l).is_ok())
                    && host::rt_write_broadcast(&mut port, Dest::Broadcast, &cmds).is_ok()
            }
            _ => {
                seq = BroadcastQuery::next_sequence(seq);
                let q = BroadcastQuery {
                    sequence: seq,
                    board_mask: 0xF,
                };
                host::hub_query_read(&mut port, Topology::EthernetOnly, 0, q, &[l; 4], &mut hub)
                    .is_ok()
                    && host::rt_write_broadcast(&mut port, Dest::Broadcast, &cmds).is_ok()
            }
        };
        if !ok {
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
