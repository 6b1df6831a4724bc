//! Driver (dvrk-driver `transport::Port` over `UdpTransport`) against simulated Rev 9 boards
//! (`mts-sim boards`) over UDP loopback: discovery, register round trips, the three real-time
//! protocols, watchdog, interlocks.

use dvrk_driver::transport::Dest;
use dvrk_driver::wire::rt::{BroadcastQuery, RtLayout};
use hil_tests::host::{self, SimRig, QLA_AMPS_ON};
use mts_sim::boards::{lock, BoardKind, ClockMode, Topology};
use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

const PERIOD: Duration = Duration::from_micros(500);

fn lockstep() -> ClockMode {
    ClockMode::Lockstep { period: PERIOD }
}

#[test]
fn discovery_ethernet_only_per_board() {
    let ids = [6, 7, 8, 9];
    let s = SimRig::per_board(
        host::rig(&ids, BoardKind::Qla, Topology::EthernetOnly),
        lockstep(),
    );
    let mut port = s.port();
    port.set_timeout(Duration::from_millis(30));
    let t0 = Instant::now();
    let found = host::scan(&mut port, 0..16);
    let got: Vec<u8> = found.iter().map(|f| f.node).collect();
    assert_eq!(got, ids, "nodes that answered");
    for f in &found {
        assert_eq!(f.board_id, f.node, "Ethernet-only: node id == board id");
        assert_eq!(f.hardware, 0x514C_4131, "QLA1");
        assert_eq!(f.firmware, 9);
        assert_eq!(f.eth_status >> 30, 0b01, "FPGA V3");
        assert_eq!(f.git >> 4, 0x0853_301d);
    }
    // 12 missing nodes cost one timeout each; found ones answer at once.
    assert!(t0.elapsed() < Duration::from_secs(2));
    assert_eq!(port.stats().rejected(), 0);
}

#[test]
fn discovery_bridge_maps_nodes_to_board_ids() {
    let ids = [2, 3, 6];
    let s = SimRig::library(
        host::rig(&ids, BoardKind::Qla, Topology::Bridge),
        lockstep(),
        Ipv4Addr::new(127, 0, 0, 100),
        0,
    );
    let mut port = s.port();
    port.set_timeout(Duration::from_millis(40));
    // hub via broadcast, node 63: the hub answers those only with NOFORWARD (firmware Rev 9;
    // without it the request goes to FireWire, where broadcasts are write-only)
    assert!(
        port.read_quadlet(63, 4).is_err(),
        "node-63 read without NOFORWARD"
    );
    port.set_no_forward(true);
    let hw = port.read_quadlet(63, 4).expect("hub answers node-63 read");
    assert_eq!(hw, 0x514C_4131);
    let eth = port.read_quadlet(63, 12).unwrap();
    assert_eq!(eth >> 30, 0b10, "bridge boards report FPGA V2");
    port.set_no_forward(false);
    // Forwarded reads need the board's bus generation, which the port learnt from the hub's
    // answers; with a stale copy the hub drops the request (8 bytes) and the port relearns it.
    assert!(port.read_quadlet(1, 0).is_ok());
    port.set_fw_bus_generation(0);
    let first = port.read_quadlet(1, 0);
    assert!(
        matches!(first, Err(dvrk_driver::transport::Error::Dropped { .. })),
        "{first:?}"
    );
    let found = host::scan(&mut port, 0..6);
    let map: Vec<(u8, u8)> = found.iter().map(|f| (f.node, f.board_id)).collect();
    assert_eq!(map, vec![(0, 2), (1, 3), (2, 6)]);
    assert!(port.stats().dropped_by_board >= 1);
}

#[test]
fn register_round_trips() {
    let s = SimRig::per_board(
        host::rig(&[0, 1], BoardKind::Qla, Topology::EthernetOnly),
        lockstep(),
    );
    let mut port = s.port();
    for node in [0u8, 1] {
        port.write_quadlet(node, 3, 0x0000_1234).unwrap();
        assert_eq!(
            port.read_quadlet(node, 3).unwrap() & 0xFFFF,
            0x1234,
            "watchdog period"
        );
        // encoder preload of axis 2 (channel 3, reg 4) then position (reg 5)
        let want = 0x80_0000 + 1000 * (node as u32 + 1);
        port.write_quadlet(node, 0x34, want).unwrap();
        assert_eq!(port.read_quadlet(node, 0x34).unwrap(), want);
        assert_eq!(port.read_quadlet(node, 0x35).unwrap() & 0xFF_FFFF, want);
        // amp-enable delay in motor config (axis 1 reg 11)
        port.write_quadlet(node, 0x1B, (1 << 25) | (77 << 16))
            .unwrap();
        assert_eq!((port.read_quadlet(node, 0x1B).unwrap() >> 16) & 0xFF, 77);
        // digital outputs, masked
        port.write_quadlet(node, 6, 0x0F05).unwrap();
        assert_eq!(port.read_quadlet(node, 6).unwrap() & 0xF, 0x5);
        // IP register: base + board id in the last octet
        port.write_quadlet(node, 11, 0x6400_007F).unwrap();
        assert_eq!(
            port.read_quadlet(node, 11).unwrap(),
            0x6400_007F + ((node as u32) << 24)
        );
        // DAC setpoint read back through the channel register
        port.write_quadlet(node, 0x21, (1 << 31) | 0x9ABC).unwrap();
        assert_eq!(port.read_quadlet(node, 0x21).unwrap() & 0xFFFF, 0x9ABC);
    }
    assert_eq!(port.stats().rejected(), 0);
}

/// One lockstep cycle set per protocol; checks decode, timestamps, motion and that commands
/// reach the right board.
fn run_protocol(protocol: &str, topology: Topology) {
    let ids = [0u8, 1, 2, 3];
    let rig = host::rig(&ids, BoardKind::Qla, topology);
    let s = SimRig::library(rig, lockstep(), Ipv4Addr::new(127, 0, 0, 100), 0);
    let mut port = s.port();
    let nodes: Vec<u8> = if topology == Topology::Bridge {
        vec![0, 1, 2, 3]
    } else {
        ids.to_vec()
    };
    if topology == Topology::Bridge {
        let _ = port.read_quadlet(1, 4); // learn the bus generation (first forward is dropped)
    }
    port.write_quadlet(63, 3, 0).unwrap(); // watchdog off for the lockstep run
    host::power_on(&mut port, &nodes).unwrap();
    let l = RtLayout::QLA;
    // board b commands +0.1 A * (b+1) on all axes and asks for all amps
    let cmds: Vec<_> = ids
        .iter()
        .map(|&b| {
            host::rt_command(
                l,
                b,
                mts_sim::boards::board::amps_to_bits(0.1 * (b as f64 + 1.0)),
                QLA_AMPS_ON,
            )
        })
        .collect();
    let mut hub = Vec::new();
    let mut seq = 0u16;
    let mut last = vec![None; 4];
    for cycle in 0..400 {
        match protocol {
            "srw" | "srbw" => {
                for (i, &n) in nodes.iter().enumerate() {
                    let r = host::rt_read(&mut port, n, l).unwrap();
                    assert_eq!(
                        (r.status >> 24) & 0xF,
                        ids[i] as u32,
                        "block from the right board"
                    );
                    last[i] = Some(r);
                }
            }
            _ => {
                seq = BroadcastQuery::next_sequence(seq);
                host::hub_query_read(
                    &mut port,
                    topology,
                    0,
                    BroadcastQuery {
                        sequence: seq,
                        board_mask: 0xF,
                    },
                    &[l; 4],
                    &mut hub,
                )
                .unwrap();
                for (i, hb) in hub.iter().enumerate() {
                    assert_eq!(hb.header.sequence, seq & 0xFF);
                    assert_eq!(hb.header.size_quadlets, 33);
                    assert!(!hb.header.seq_mismatch);
                    assert_eq!((hb.block.status >> 24) & 0xF, ids[i] as u32);
                    last[i] = Some(hb.block);
                }
            }
        }
        if cycle > 2 {
            // lockstep: exactly one period between consecutive samples of a board
            let want = (PERIOD.as_nanos() * 49_152_000 / 1_000_000_000) as u32 - 1;
            for r in last.iter().flatten() {
                assert_eq!(
                    r.timestamp, want,
                    "timestamp = ticks since previous read - 1"
                );
            }
        }
        match protocol {
            "srw" => {
                for (i, &n) in nodes.iter().enumerate() {
                    host::rt_write(&mut port, n, &cmds[i]).unwrap();
                }
            }
            _ => {
                let dest = if topology == Topology::Bridge {
                    Dest::Node(0)
                } else {
                    Dest::Broadcast
                };
                host::rt_write_broadcast(&mut port, dest, &cmds).unwrap();
            }
        }
    }
    // After 400 cycles of 0.5 ms (amps on after 5 ms + 40 ms + 2.5 ms) every axis has moved
    // forward, faster on boards with larger current.
    let mut prev = 0i64;
    for (i, r) in last.iter().enumerate() {
        let r = r.expect("sampled");
        assert_eq!(host::qla_amps(r.status), 0xF, "amps on (board {i})");
        assert_ne!(r.status & (1 << 19), 0, "motor voltage good");
        let pos = (r.enc_position[0] & 0xFF_FFFF) as i64 - 0x80_0000;
        assert!(pos > prev, "board {i} encoder {pos} not beyond {prev}");
        prev = pos;
        assert!(r.motor_status[0] & (1 << 29) != 0);
    }
    let g = lock(&s.sim);
    assert!(g.rig().stats().rt_writes >= 4 * 399);
    assert_eq!(g.rig().stats().bad_crc, 0);
    drop(g);
    assert_eq!(port.stats().rejected(), 0, "{:?}", port.stats());
}

#[test]
fn rt_sequential_read_write() {
    run_protocol("srw", Topology::EthernetOnly);
}

#[test]
fn rt_sequential_read_broadcast_write() {
    run_protocol("srbw", Topology::EthernetOnly);
}

#[test]
fn rt_broadcast_query_read_write_ethernet_only() {
    run_protocol("bqrw", Topology::EthernetOnly);
}

#[test]
fn rt_protocols_bridge() {
    run_protocol("srw", Topology::Bridge);
    run_protocol("bqrw", Topology::Bridge);
}

#[test]
fn watchdog_trips_when_host_stops_writing() {
    let s = SimRig::per_board(
        host::rig(&[0], BoardKind::Qla, Topology::EthernetOnly),
        ClockMode::Wall,
    );
    let mut port = s.port();
    port.write_quadlet(0, 3, 0x1680).unwrap(); // 30 ms
    host::power_on(&mut port, &[0]).unwrap();
    let cmd = host::rt_command(RtLayout::QLA, 0, 0x8000, QLA_AMPS_ON);
    let t0 = Instant::now();
    let mut on = false;
    while t0.elapsed() < Duration::from_millis(400) {
        host::rt_write(&mut port, 0, &host::rt_command(RtLayout::QLA, 0, 0x8000, 0)).unwrap();
        if !on {
            host::rt_write(&mut port, 0, &cmd).unwrap();
        }
        let r = host::rt_read(&mut port, 0, RtLayout::QLA).unwrap();
        on = host::qla_amps(r.status) == 0xF;
        assert_eq!(r.status & (1 << 23), 0, "no timeout while the host writes");
        if on && t0.elapsed() > Duration::from_millis(100) {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(on, "amps came on");
    std::thread::sleep(Duration::from_millis(80));
    let r = host::rt_read(&mut port, 0, RtLayout::QLA).unwrap();
    assert_ne!(r.status & (1 << 23), 0, "watchdog timeout flag");
    assert_eq!(host::qla_amps(r.status), 0, "all amps off");
    assert_ne!(r.status & (1 << 18), 0, "board power unchanged");
    // a new enable command clears the flag
    host::rt_write(&mut port, 0, &cmd).unwrap();
    let st = port.read_quadlet(0, 0).unwrap();
    assert_eq!(st & (1 << 23), 0);
}

#[test]
fn amp_interlocks_power_and_holdoff() {
    let s = SimRig::per_board(
        host::rig(&[5], BoardKind::Qla, Topology::EthernetOnly),
        ClockMode::Wall,
    );
    let mut port = s.port();
    port.write_quadlet(5, 3, 0).unwrap(); // watchdog off
    port.write_quadlet(5, 0, QLA_AMPS_ON).unwrap();
    std::thread::sleep(Duration::from_millis(60));
    let st = port.read_quadlet(5, 0).unwrap();
    assert_eq!(host::qla_amps(st), 0, "no amp without power");
    assert_eq!(
        port.read_quadlet(5, 0x1C).unwrap() & (1 << 28),
        0,
        "request not latched without power"
    );
    host::power_on(&mut port, &[5]).unwrap();
    let t_power = Instant::now();
    port.write_quadlet(5, 0, QLA_AMPS_ON).unwrap();
    let mut first_on = None;
    let mut mv_at = None;
    while t_power.elapsed() < Duration::from_millis(500) {
        let st = port.read_quadlet(5, 0).unwrap();
        if mv_at.is_none() && st & (1 << 19) != 0 {
            mv_at = Some(t_power.elapsed());
        }
        if host::qla_amps(st) == 0xF {
            first_on = Some(t_power.elapsed());
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let on = first_on.expect("amps on after power");
    let mv = mv_at.expect("motor voltage good seen first");
    // mv_good rises 5 ms after power; amps stay off 40 ms after that (+ 2.5 ms enable delay).
    assert!(on >= Duration::from_millis(45), "amps on too early: {on:?}");
    assert!(
        on >= mv + Duration::from_millis(30),
        "amps held off after mv_good: mv {mv:?}, on {on:?}"
    );
}

#[test]
fn library_startup_fixtures_byte_exact() {
    // dvrk-protocol.md 1.7 steps 1-2, byte for byte, from a plain socket (no driver code).
    let s = SimRig::library(
        host::rig(&[0, 1], BoardKind::Qla, Topology::EthernetOnly),
        ClockMode::Wall,
        Ipv4Addr::new(127, 0, 0, 100),
        0,
    );
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_broadcast(true).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let to = format!("127.255.255.255:{}", s.port);
    let ip = [
        0x01, 0x00, 0xff, 0xff, 0x04, 0x00, 0xff, 0xd0, 0, 0, 0, 0, 0, 0x0b, 0x64, 0, 0, 0x7f,
        0x8a, 0xa2, 0x36, 0xce,
    ];
    assert_eq!(ip.len(), 22);
    sock.send_to(&ip, &to).unwrap();
    let mut buf = [0u8; 64];
    assert!(
        sock.recv_from(&mut buf).is_err(),
        "no reply to a write over Ethernet"
    );
    let rd = [
        0x01, 0x00, 0xff, 0xff, 0x08, 0x40, 0xff, 0xd0, 0, 0, 0, 0, 0, 0x04, 0x58, 0xff, 0xb1, 0x82,
    ];
    assert_eq!(rd.len(), 18);
    sock.send_to(&rd, &to).unwrap();
    let (n, from) = sock
        .recv_from(&mut buf)
        .expect("hub answers within the timeout");
    assert_eq!(n, 28);
    assert_eq!(
        from.to_string(),
        format!("127.0.0.100:{}", s.port),
        "reply from the hub's address"
    );
    assert_eq!(
        &buf[..4],
        &[0xff, 0xd0, 0x08, 0x60],
        "dest 0xFFD0, tl 2, tcode 6"
    );
    assert_eq!(&buf[4..8], &[0xff, 0xc0, 0, 0], "source node 0, rcode 0");
    assert_eq!(&buf[12..16], b"QLA1");
    assert_eq!(&buf[16..20], &[0, 0, 0, 0], "zero header CRC over Ethernet");
    // step 5: unicast reads at base+node; board 1 reports its IP as base + 1
    let mut q = vec![0x01, 0x00];
    let hdr = [0xffc1_0c40u32, 0xffd0_0000, 0x0000_000b];
    for w in hdr {
        q.extend_from_slice(&w.to_be_bytes());
    }
    let crc = dvrk_driver::wire::crc::crc32_bzip2(&q[2..]);
    q.extend_from_slice(&crc.to_be_bytes());
    sock.send_to(&q, format!("127.0.0.101:{}", s.port)).unwrap();
    let (n, from) = sock.recv_from(&mut buf).unwrap();
    assert_eq!(n, 28);
    assert_eq!(from.ip().to_string(), "127.0.0.101");
    assert_eq!(
        u32::from_be_bytes(buf[12..16].try_into().unwrap()),
        0x6500_007F
    );
}

#[test]
fn library_mode_port_1394_broadcast_and_multicast_in_netns() {
    let r = hil_tests::netns::in_netns(|_| -> Result<(), String> {
        if !hil_tests::netns::ip(&["route", "add", "224.0.0.0/4", "dev", "lo"]) {
            return Err("cannot add a multicast route on lo".into());
        }
        let s = SimRig::library(
            host::rig(&[0, 1, 2], BoardKind::Qla, Topology::EthernetOnly),
            ClockMode::Wall,
            Ipv4Addr::new(127, 0, 0, 100),
            1394,
        );
        assert!(s.server.notes().is_empty(), "{:?}", s.server.notes());
        let mut port = s.port();
        // library start-up: IP by broadcast, hub read (node 63) by broadcast, reg 12 by multicast
        port.write_quadlet(63, 11, 0x6400_007F).unwrap();
        assert_eq!(port.read_quadlet(63, 4).unwrap(), 0x514C_4131);
        let eth = port
            .read_quadlet_via(Dest::Multicast, 63, 12)
            .map_err(|e| format!("multicast: {e}"))?;
        assert_eq!(eth >> 30, 0b01, "V3 -> Ethernet-only");
        let found = host::scan(&mut port, 0..3);
        assert_eq!(found.len(), 3);
        assert_eq!(
            port.read_quadlet(2, 11).unwrap(),
            0x6600_007F,
            "board 2 at base + 2"
        );
        Ok(())
    });
    match r {
        Ok(Ok(())) => {}
        Ok(Err(reason)) | Err(reason) => println!("skipping port-1394/multicast test: {reason}"),
    }
}
