//! Driver (`CanTransport` over the in-memory CAN FD bus) against simulated boards served with
//! `mts_sim::boards::serve_can`: discovery, register round trips, sequential and broadcast-query
//! real-time cycles, all through the ISO 15765-2-style segmentation.

use dvrk_driver::board::port::Port;
use dvrk_driver::board::rt::RtProtocol;
use dvrk_driver::transport::can::{CanTransport, MemCanBus};
use dvrk_driver::transport::Dest;
use hil_tests::host;
use mts_sim::boards::{self, BoardKind, ClockMode, Topology};
use std::time::Duration;

#[test]
fn can_bus_discovery_registers_and_rt_cycles() {
    let ids = [0u8, 1, 2];
    let sim = boards::shared(
        host::rig(&ids, BoardKind::Qla, Topology::EthernetOnly),
        ClockMode::Lockstep {
            period: Duration::from_micros(500),
        },
    );
    let bus = MemCanBus::new();
    let server = boards::serve_can(&sim, bus.node(), "mem");
    let mut port = Port::new(CanTransport::new(bus.node(), "can:mem"));
    port.set_timeout(Duration::from_millis(50));

    // hub via broadcast id 0x63F
    assert_eq!(port.read_quadlet(63, 4).unwrap(), 0x514C_4131);
    let found = host::discover(&mut port, 4, None).unwrap();
    assert_eq!(found.boards.iter().map(|f| f.node).collect::<Vec<_>>(), ids);
    assert!(found
        .boards
        .iter()
        .all(|f| f.firmware == 9 && f.board_id == f.node));
    port.set_timeout(Duration::from_millis(300));

    // register round trip
    port.write_quadlet(2, 0x24, 0x80_1234).unwrap();
    assert_eq!(port.read_quadlet(2, 0x25).unwrap() & 0xFF_FFFF, 0x80_1234);

    // multi-frame block reads (128 B) and writes (24 B), then the hub (3 x 33 + 1 quadlets)
    host::power_on(&mut port, &found, true).unwrap();
    let mut rt = host::controller(&found, RtProtocol::SequentialReadWrite).unwrap();
    for _ in 0..150 {
        rt.read(&mut port).unwrap();
        host::command_all(&mut rt, |_| 0x8400, true);
        rt.write(&mut port).unwrap();
    }
    let mut hub = host::controller(&found, RtProtocol::BroadcastQueryReadWrite).unwrap();
    hub.set_broadcast_dest(Dest::Broadcast);
    hub.read(&mut port).unwrap();
    assert_eq!(hub.stats().stale_hub, 0);
    for (i, st) in hub.states().iter().enumerate() {
        assert!(st.valid);
        assert_eq!(st.board_id, ids[i]);
        assert_eq!(
            host::qla_amps(st.status),
            0xF,
            "amps on after 75 ms of cycles"
        );
    }
    assert_eq!(port.stats().rejected(), 0, "{:?}", port.stats());
    server.shutdown();
}
