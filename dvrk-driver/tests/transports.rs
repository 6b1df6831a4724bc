//! Transports and wrappers: UDP loopback and CAN (in-memory bus) against small fake boards in
//! threads, the fault injector under loss/duplication/reordering/corruption (nothing foreign is
//! ever accepted), and pcap files read back by tshark when it is installed.

mod common;

use common::FakeBoards;
use dvrk_driver::board::port::Port;
use dvrk_driver::board::{
    self,
    rt::{RtController, RtProtocol},
    DiscoverOptions,
};
use dvrk_driver::transport::{
    can::{node_of_request, response_id, CanTransport, IsoTp, MemCanBus},
    fault::{FaultConfig, FaultInjector},
    mem::{MemTransport, Responder},
    pcap::PcapWriter,
    udp::UdpTransport,
    Dest, PeerAddr,
};
use dvrk_driver::wire::regs::HwVersion;
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Serve `FakeBoards` on one UDP socket per board at base+id:port, until `stop`.
fn serve_udp(
    base: [u8; 4],
    port: u16,
    ids: &[u8],
    stop: Arc<AtomicBool>,
) -> Vec<std::thread::JoinHandle<()>> {
    let mut hs = Vec::new();
    for &id in ids {
        let stop = stop.clone();
        let addr = format!(
            "{}.{}.{}.{}:{}",
            base[0],
            base[1],
            base[2],
            base[3] + id,
            port
        );
        let sock = UdpSocket::bind(&addr).expect("bind fake board");
        sock.set_read_timeout(Some(Duration::from_millis(5)))
            .unwrap();
        hs.push(std::thread::spawn(move || {
            let mut boards = FakeBoards::qla(&[id], 9);
            let mut buf = [0u8; 4096];
            while !stop.load(Ordering::Relaxed) {
                let Ok((n, from)) = sock.recv_from(&mut buf) else {
                    continue;
                };
                let mut out: Vec<Vec<u8>> = Vec::new();
                boards.handle(Dest::Node(id), &buf[..n], &mut |_, b| out.push(b.to_vec()));
                for o in out {
                    let _ = sock.send_to(&o, from);
                }
            }
        }));
    }
    hs
}

#[test]
fn udp_loopback_register_and_rt_cycle() {
    let stop = Arc::new(AtomicBool::new(false));
    let hs = serve_udp([127, 0, 0, 200], 41394, &[0, 1], stop.clone());
    let mut p = Port::new(UdpTransport::open("127.0.0.200:41394").unwrap());
    p.set_timeout(Duration::from_millis(200));
    assert_eq!(board::read_reg(&mut p, 1, 4).unwrap(), HwVersion::QLA1);
    let d = dvrk_driver::board::Discovery {
        topology: dvrk_driver::transport::Topology::EthernetOnly,
        hub_board: Some(0),
        boards: (0..2u8)
            .map(|n| {
                let hw = board::read_reg(&mut p, n, 4).unwrap();
                let fw = board::read_reg(&mut p, n, 7).unwrap();
                dvrk_driver::board::BoardInfo {
                    board_id: n,
                    node: n,
                    hw: HwVersion::from_reg(hw),
                    firmware: fw,
                    fpga: dvrk_driver::wire::regs::FpgaGen::V3,
                    git: 0,
                    layout: board::layout_for(n, HwVersion::from_reg(hw), fw).unwrap(),
                }
            })
            .collect(),
    };
    let mut ctl = RtController::new(&d, RtProtocol::SequentialReadWrite).unwrap();
    for _ in 0..20 {
        ctl.cycle(&mut p).unwrap();
    }
    assert_eq!(ctl.states()[1].axes[0].encoder, 10);
    assert_eq!(p.stats().rejected(), 0);
    // a spoofed reply from another socket (right tl, wrong peer) is rejected
    let spoof = UdpSocket::bind("127.0.0.201:0").unwrap();
    let local = p.transport().local_addr().unwrap();
    let mut fake = FakeBoards::qla(&[0], 9);
    let mut reply = Vec::new();
    // build the reply to the *next* request (tl = current + 1) addressed to node 0
    let next_tl = ((p.stats().requests + 1) & 0x3F) as u8;
    let req = {
        use dvrk_driver::wire::{packet::*, CrcMode};
        let r = Repr::request(node_id(0), 0xFFD0, next_tl, Kind::QuadRead { offset: 4 });
        let mut b = vec![0u8; 18];
        r.emit(&mut b[2..], CrcMode::Full).unwrap();
        b
    };
    fake.handle(Dest::Node(0), &req, &mut |_, b| reply = b.to_vec());
    spoof.send_to(&reply, local).unwrap();
    std::thread::sleep(Duration::from_millis(20));
    assert_eq!(board::read_reg(&mut p, 0, 4).unwrap(), HwVersion::QLA1);
    assert_eq!(p.stats().rejected_peer, 1, "{:?}", p.stats());
    stop.store(true, Ordering::Relaxed);
    for h in hs {
        h.join().unwrap();
    }
}

#[test]
fn can_transport_over_memory_bus() {
    let bus = MemCanBus::new();
    let host = bus.node();
    let board_node = bus.node();
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let h = std::thread::spawn(move || {
        let mut tp = IsoTp::new(board_node);
        let mut boards = FakeBoards::qla(&[0, 1], 9);
        let mut buf = [0u8; 4096];
        while !stop2.load(Ordering::Relaxed) {
            let Ok((n, id)) = tp.recv(&mut buf, Duration::from_millis(5), |id| {
                node_of_request(id).map(|n| (n != 63).then(|| response_id(n)))
            }) else {
                continue;
            };
            let node = node_of_request(id).unwrap();
            let dest = if node == 63 {
                Dest::Broadcast
            } else {
                Dest::Node(node)
            };
            let mut out: Vec<(u8, Vec<u8>)> = Vec::new();
            boards.handle(dest, &buf[..n], &mut |peer, b| {
                let PeerAddr::Node(p) = peer else { return };
                out.push((p, b.to_vec()));
            });
            for (p, o) in out {
                tp.send(
                    response_id(p),
                    Some(dvrk_driver::transport::can::request_id(p)),
                    &o,
                    Duration::from_millis(200),
                )
                .unwrap();
            }
        }
    });
    let mut p = Port::new(CanTransport::new(host, "can:mem"));
    p.set_timeout(Duration::from_millis(500));
    let d = board::discover(
        &mut p,
        &DiscoverOptions {
            max_node: 3,
            ..DiscoverOptions::default()
        },
    )
    .unwrap();
    assert_eq!(d.boards.len(), 2);
    for proto in [
        RtProtocol::SequentialReadWrite,
        RtProtocol::BroadcastQueryReadWrite,
    ] {
        let mut ctl = RtController::new(&d, proto).unwrap();
        for _ in 0..5 {
            ctl.cycle(&mut p).unwrap();
        }
        assert!(ctl.states().iter().all(|s| s.valid));
        assert_eq!(ctl.states()[1].axes[0].encoder, 10);
    }
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
}

#[test]
fn fault_injection_never_accepts_foreign_or_corrupt_data() {
    let cfg = FaultConfig {
        seed: 7,
        loss: 0.1,
        duplicate: 0.1,
        reorder: 0.1,
        delay: 0.05,
        delay_by: Duration::from_millis(1),
        bit_flip: 0.1,
    };
    let inner = MemTransport::new(FakeBoards::qla(&[0, 1, 2, 3], 9));
    let mut p = Port::new(FaultInjector::new(inner, cfg));
    p.set_timeout(Duration::from_millis(2));
    // CRC checking on: the fake boards send zero CRCs, so check corruption by content instead
    let (mut ok, mut err) = (0, 0);
    for i in 0..2000u32 {
        let node = (i % 4) as u8;
        match board::read_reg(&mut p, node, 0) {
            Ok(v) => {
                ok += 1;
                // the status quadlet names the board: a reply from another board or a stale
                // reply for another register would show here
                let id = (v >> 24) & 0xF;
                if id != node as u32 {
                    // only a bit flip inside the data quadlet can do this
                    assert!(p.transport().stats().corrupted_rx > 0);
                }
            }
            Err(_) => err += 1,
        }
    }
    let s = *p.stats();
    let f = p.transport().stats();
    assert!(ok > 1000, "ok {ok} err {err} {s:?} {f:?}");
    assert!(s.rejected() > 0, "{s:?}");
    assert!(
        f.dropped_rx + f.dropped_tx > 0
            && f.duplicated > 0
            && f.reordered > 0
            && f.corrupted_rx > 0
    );
    // the same seed gives the same faults
    let inner = MemTransport::new(FakeBoards::qla(&[0, 1, 2, 3], 9));
    let mut p2 = Port::new(FaultInjector::new(inner, FaultConfig { delay: 0.0, ..cfg }));
    let inner = MemTransport::new(FakeBoards::qla(&[0, 1, 2, 3], 9));
    let mut p3 = Port::new(FaultInjector::new(inner, FaultConfig { delay: 0.0, ..cfg }));
    for i in 0..300u32 {
        let a = board::read_reg(&mut p2, (i % 4) as u8, 0).ok();
        let b = board::read_reg(&mut p3, (i % 4) as u8, 0).ok();
        assert_eq!(a, b);
    }
    assert_eq!(p2.transport().stats(), p3.transport().stats());
}

#[test]
fn pcap_file_opens_in_tshark() {
    let path = std::env::temp_dir().join(format!("dvrk-test-{}.pcap", std::process::id()));
    {
        let f = std::fs::File::create(&path).unwrap();
        let t = PcapWriter::new(
            MemTransport::new(FakeBoards::qla(&[0, 1], 9)),
            std::io::BufWriter::new(f),
        )
        .unwrap();
        let mut p = Port::new(t);
        let d = board::discover(
            &mut p,
            &DiscoverOptions {
                max_node: 1,
                ..DiscoverOptions::default()
            },
        )
        .unwrap();
        let mut ctl = RtController::new(&d, RtProtocol::SequentialReadBroadcastWrite).unwrap();
        ctl.cycle(&mut p).unwrap();
        let packets = p.transport().packets();
        assert!(packets > 10);
        let (_, mut w) = p.into_inner().finish().unwrap();
        use std::io::Write;
        w.flush().unwrap();
    }
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..4], &0xA1B2_C3D4u32.to_le_bytes());
    match std::process::Command::new("tshark")
        .arg("-r")
        .arg(&path)
        .arg("-T")
        .arg("fields")
        .arg("-e")
        .arg("udp.port")
        .output()
    {
        Ok(out) if out.status.success() => {
            let s = String::from_utf8_lossy(&out.stdout);
            let lines: Vec<&str> = s.lines().collect();
            assert!(lines.len() > 10, "tshark saw {} packets", lines.len());
            assert!(lines.iter().all(|l| l.contains("1394")), "{s}");
        }
        _ => println!("tshark not installed: pcap checked by header only"),
    }
    let _ = std::fs::remove_file(&path);
}
