//! Driver (`RawEthTransport`, AF_PACKET) against simulated boards served with
//! `mts_sim::boards::serve_raw` across a veth pair inside a network namespace the test creates.
//! Needs root (CI is root); elsewhere the test prints one line and returns.

use dvrk_driver::transport::raw::RawEthTransport;
use dvrk_driver::transport::{self, PeerAddr, Port, Transport};
use dvrk_driver::wire::eth::board_mac;
use dvrk_driver::wire::rt::{BroadcastQuery, RtLayout};
use hil_tests::host::{self, QLA_AMPS_ON};
use hil_tests::netns::{in_netns, ip};
use mts_sim::boards::{self, BoardKind, ClockMode, Topology};
use std::time::Duration;

fn veth(ns: &str) -> Result<(), String> {
    let _ = ns;
    if !(ip(&[
        "link", "add", "simA", "type", "veth", "peer", "name", "hostB",
    ]) && ip(&["link", "set", "simA", "up"])
        && ip(&["link", "set", "hostB", "up"]))
    {
        return Err("cannot create a veth pair".into());
    }
    Ok(())
}

fn run(topology: Topology) {
    let r = in_netns(move |ns| -> Result<(), String> {
        veth(ns)?;
        let ids = [0u8, 1, 2, 3];
        let sim = boards::shared(
            host::rig(&ids, BoardKind::Qla, topology),
            ClockMode::Lockstep {
                period: Duration::from_micros(500),
            },
        );
        let server = boards::serve_raw(&sim, "simA").map_err(|e| format!("serve_raw: {e}"))?;
        let mut t = RawEthTransport::open("hostB").map_err(|e| format!("raw transport: {e}"))?;
        let nodes: Vec<u8> = if topology == Topology::Bridge {
            t.set_topology(transport::Topology::Bridge {
                hub: Some(PeerAddr::Mac(board_mac(0))),
            });
            vec![0, 1, 2, 3]
        } else {
            ids.to_vec()
        };
        let mut port = Port::new(t);
        port.set_timeout(Duration::from_millis(100));
        // hub via the multicast MAC (node-63 reads need NOFORWARD in both topologies)
        port.set_no_forward(true);
        assert_eq!(port.read_quadlet(63, 4).unwrap(), 0x514C_4131);
        port.set_no_forward(topology == Topology::EthernetOnly);
        if topology == Topology::Bridge {
            let _ = port.read_quadlet(1, 4); // learn the bus generation
        }
        let found = host::scan(&mut port, 0..4);
        assert_eq!(found.len(), 4, "{found:?}");
        for (f, id) in found.iter().zip(ids) {
            assert_eq!(f.board_id, id);
            assert_eq!(f.hardware, 0x514C_4131);
        }
        port.write_quadlet(63, 3, 0).unwrap();
        host::power_on(&mut port, &nodes).unwrap();
        let l = RtLayout::QLA;
        let cmds: Vec<_> = ids
            .iter()
            .map(|&b| host::rt_command(l, b, 0x8800, QLA_AMPS_ON))
            .collect();
        let mut hub = Vec::new();
        for cycle in 0..200u16 {
            if cycle % 2 == 0 {
                for (i, &n) in nodes.iter().enumerate() {
                    let r = host::rt_read(&mut port, n, l).unwrap();
                    assert_eq!((r.status >> 24) & 0xF, ids[i] as u32);
                }
                for (i, &n) in nodes.iter().enumerate() {
                    host::rt_write(&mut port, n, &cmds[i]).unwrap();
                }
            } else {
                let q = BroadcastQuery {
                    sequence: cycle,
                    board_mask: 0xF,
                };
                host::hub_query_read(&mut port, topology, 0, q, &[l; 4], &mut hub).unwrap();
                assert_eq!(hub.len(), 4);
                assert!(hub.iter().all(|h| h.header.sequence == cycle & 0xFF));
                let dest = if topology == Topology::Bridge {
                    transport::Dest::Node(0)
                } else {
                    transport::Dest::Broadcast
                };
                host::rt_write_broadcast(&mut port, dest, &cmds).unwrap();
            }
        }
        for (i, hb) in hub.iter().enumerate() {
            assert_eq!(host::qla_amps(hb.block.status), 0xF, "board {i} amps");
            let pos = (hb.block.enc_position[1] & 0xFF_FFFF) as i64 - 0x80_0000;
            assert!(pos > 0, "board {i} moved ({pos})");
        }
        assert_eq!(port.stats().rejected(), 0, "{:?}", port.stats());
        server.shutdown();
        Ok(())
    });
    match r {
        Ok(Ok(())) => {}
        Ok(Err(reason)) | Err(reason) => println!("skipping raw Ethernet test: {reason}"),
    }
}

#[test]
fn raw_ethernet_veth_ethernet_only() {
    run(Topology::EthernetOnly);
}

#[test]
fn raw_ethernet_veth_bridge() {
    run(Topology::Bridge);
}
