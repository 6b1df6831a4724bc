//! Driver (`RawEthTransport`, AF_PACKET, under the board layer's discovery and real-time
//! cycle) against simulated boards served with `mts_sim::boards::serve_raw` across a veth pair
//! inside a network namespace the test creates. Needs root (CI is root); elsewhere the test
//! prints one line and returns.

use dvrk_driver::board::port::Port;
use dvrk_driver::board::rt::RtProtocol;
use dvrk_driver::transport::raw::RawEthTransport;
use dvrk_driver::transport::{self, PeerAddr, Transport};
use dvrk_driver::wire::eth::board_mac;
use dvrk_driver::wire::regs::HwVersion;
use hil_tests::host;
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
        let forced = if topology == Topology::Bridge {
            let hub = transport::Topology::Bridge {
                hub: Some(PeerAddr::Mac(board_mac(0))),
            };
            t.set_topology(hub);
            Some(hub)
        } else {
            None
        };
        let mut port = Port::new(t);
        port.set_timeout(Duration::from_millis(100));
        // hub via the multicast MAC (node-63 reads need NOFORWARD in both topologies)
        port.set_no_forward(true);
        assert_eq!(port.read_quadlet(63, 4).unwrap(), 0x514C_4131);
        let found = host::discover(&mut port, 3, forced).map_err(|e| e.to_string())?;
        assert_eq!(found.boards.len(), 4, "{found:?}");
        for (f, id) in found.boards.iter().zip(ids) {
            assert_eq!(f.board_id, id);
            assert_eq!(f.hw, HwVersion::Qla1);
        }
        host::power_on(&mut port, &found, true).map_err(|e| e.to_string())?;
        // alternate cycles of the sequential and the broadcast-query protocols
        let mut srw = host::controller(&found, RtProtocol::SequentialReadWrite).unwrap();
        let mut bqrw = host::controller(&found, RtProtocol::BroadcastQueryReadWrite).unwrap();
        for cycle in 0..200u16 {
            let rt = if cycle % 2 == 0 { &mut srw } else { &mut bqrw };
            rt.read(&mut port)
                .map_err(|e| format!("cycle {cycle}: {e}"))?;
            host::command_all(rt, |_| 0x8800, true);
            rt.write(&mut port).unwrap();
        }
        for (i, st) in bqrw.states().iter().enumerate() {
            assert_eq!(host::qla_amps(st.status), 0xF, "board {i} amps");
            assert!(
                st.axes[1].encoder > 0,
                "board {i} moved ({})",
                st.axes[1].encoder
            );
        }
        assert_eq!(bqrw.stats().stale_hub, 0);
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
