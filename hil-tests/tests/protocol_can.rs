//! Driver (`CanTransport` over the in-memory CAN FD bus) against simulated boards served with
//! `mts_sim::boards::serve_can`: discovery, register round trips, sequential and broadcast-query
//! real-time cycles, all through the ISO 15765-2-style segmentation.

use dvrk_driver::transport::can::{CanTransport, MemCanBus};
use dvrk_driver::transport::Port;
use dvrk_driver::wire::rt::{BroadcastQuery, RtLayout};
use hil_tests::host::{self, QLA_AMPS_ON};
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
    let found = host::scan(&mut port, 0..5);
    assert_eq!(found.iter().map(|f| f.node).collect::<Vec<_>>(), ids);
    assert!(found
        .iter()
        .all(|f| f.firmware == 9 && f.board_id == f.node));
    port.set_timeout(Duration::from_millis(300));

    // register round trip
    port.write_quadlet(2, 0x24, 0x80_1234).unwrap();
    assert_eq!(port.read_quadlet(2, 0x25).unwrap() & 0xFF_FFFF, 0x80_1234);

    // multi-frame block reads (128 B) and writes (24 B), then the hub (3 x 33 + 1 quadlets)
    port.write_quadlet(63, 3, 0).unwrap();
    host::power_on(&mut port, &ids).unwrap();
    let l = RtLayout::QLA;
    for _ in 0..150 {
        for &n in &ids {
            let r = host::rt_read(&mut port, n, l).unwrap();
            assert_eq!((r.status >> 24) & 0xF, n as u32);
        }
        for &n in &ids {
            host::rt_write(&mut port, n, &host::rt_command(l, n, 0x8400, QLA_AMPS_ON)).unwrap();
        }
    }
    let mut hub = Vec::new();
    host::hub_query_read(
        &mut port,
        Topology::EthernetOnly,
        0,
        BroadcastQuery {
            sequence: 9,
            board_mask: 0b111,
        },
        &[l; 3],
        &mut hub,
    )
    .unwrap();
    assert_eq!(hub.len(), 3);
    for (i, hb) in hub.iter().enumerate() {
        assert_eq!(hb.header.sequence, 9);
        assert_eq!((hb.block.status >> 24) & 0xF, ids[i] as u32);
        assert_eq!(
            host::qla_amps(hb.block.status),
            0xF,
            "amps on after 75 ms of cycles"
        );
    }
    assert_eq!(port.stats().rejected(), 0, "{:?}", port.stats());
    server.shutdown();
}
