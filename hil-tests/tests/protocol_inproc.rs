//! Driver (`MemTransport`) against simulated boards in-process (`mts_sim::boards::InProcess`,
//! the driver's `mem::Responder`), and the lockstep clock's determinism: two identical runs
//! give bit-identical real-time blocks.

use dvrk_driver::transport::mem::MemTransport;
use dvrk_driver::transport::Port;
use dvrk_driver::wire::rt::{RtLayout, RtReadRepr};
use hil_tests::host::{self, QLA_AMPS_ON};
use mts_sim::boards::{self, Arrival, BoardKind, ClockMode, InProcess, Topology};
use std::time::Duration;

fn run_once(cycles: usize) -> Vec<RtReadRepr> {
    let ids = [0u8, 1];
    let sim = boards::shared(
        host::rig(&ids, BoardKind::Qla, Topology::EthernetOnly),
        ClockMode::Lockstep {
            period: Duration::from_micros(667),
        },
    );
    let mut port = Port::new(MemTransport::new(InProcess::new(&sim, Arrival::Broadcast)));
    port.write_quadlet(63, 3, 0).unwrap();
    host::power_on(&mut port, &ids).unwrap();
    let l = RtLayout::QLA;
    let mut out = Vec::new();
    for c in 0..cycles {
        for &n in &ids {
            out.push(host::rt_read(&mut port, n, l).unwrap());
        }
        for &n in &ids {
            let bits = 0x8000 + ((c as u16 * 37 + n as u16 * 1000) % 4000);
            host::rt_write(&mut port, n, &host::rt_command(l, n, bits, QLA_AMPS_ON)).unwrap();
        }
    }
    assert_eq!(port.stats().rejected(), 0);
    out
}

#[test]
fn lockstep_runs_are_deterministic() {
    let a = run_once(300);
    let b = run_once(300);
    assert_eq!(a, b, "same commands, same lockstep clock, same blocks");
    let last = a.last().unwrap();
    assert_eq!(host::qla_amps(last.status), 0xF);
    let pos = (last.enc_position[0] & 0xFF_FFFF) as i64 - 0x80_0000;
    assert!(pos > 0, "moved ({pos})");
    // the virtual clock advanced exactly one period per cycle
    assert_eq!(
        a[10].timestamp,
        (667_000u64 * 49_152 / 1_000_000) as u32 - 1
    );
}
