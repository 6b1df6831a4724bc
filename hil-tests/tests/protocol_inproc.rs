//! Driver (`MemTransport`, the board layer's discovery and real-time cycle) against simulated
//! boards in-process (`mts_sim::boards::InProcess`, the driver's `mem::Responder`), and the
//! lockstep clock's determinism: two identical runs give bit-identical real-time blocks.

use dvrk_driver::board::port::Port;
use dvrk_driver::board::rt::RtProtocol;
use dvrk_driver::transport::mem::MemTransport;
use dvrk_driver::wire::rt::RtReadRepr;
use hil_tests::host;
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
    let found = host::discover(&mut port, 3, None).unwrap();
    assert_eq!(found.boards.len(), 2);
    host::power_on(&mut port, &found, true).unwrap();
    let mut rt = host::controller(&found, RtProtocol::SequentialReadWrite).unwrap();
    let mut out = Vec::new();
    for c in 0..cycles {
        rt.read(&mut port).unwrap();
        out.extend(rt.states().iter().map(|s| s.raw));
        host::command_all(
            &mut rt,
            |n| 0x8000 + ((c as u16 * 37 + n as u16 * 1000) % 4000),
            true,
        );
        rt.write(&mut port).unwrap();
    }
    assert_eq!(port.stats().rejected(), 0);
    assert_eq!(rt.stats().read_errors, 0);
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
