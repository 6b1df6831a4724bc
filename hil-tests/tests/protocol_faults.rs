//! Fault injection between the driver and simulated boards over UDP loopback: 10 % loss,
//! duplicates, reordering, corruption, and spoofed responses from another socket. Whatever
//! arrives, the driver must never accept stale (an earlier transaction's) or foreign (another
//! board's or another address's) data.

use dvrk_driver::board::port::Port;
use dvrk_driver::transport::fault::{FaultConfig, FaultInjector};
use dvrk_driver::transport::Error;
use dvrk_driver::wire::packet::{node_id, Kind, Rcode, Repr};
use dvrk_driver::wire::CrcMode;
use hil_tests::host::{self, SimRig};
use mts_sim::boards::{BoardKind, ClockMode, Topology};
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// A distinct preload value per (board, axis), at least 3 bits apart from every other, so one
/// flipped bit can never turn one board's value into another's.
fn preload(node: u8, axis: u8) -> u32 {
    let k = (node as u32) * 4 + axis as u32; // 0..16
    0x80_0000 | (k << 16) | (k << 8) | k
}

fn hamming(a: u32, b: u32) -> u32 {
    (a ^ b).count_ones()
}

#[test]
fn loss_duplicates_reordering_corruption_never_accept_stale_or_foreign() {
    let ids = [0u8, 1, 2, 3];
    let s = SimRig::per_board(
        host::rig(&ids, BoardKind::Qla, Topology::EthernetOnly),
        ClockMode::Lockstep {
            period: Duration::from_micros(500),
        },
    );
    // Set up without faults: distinct encoder preloads everywhere.
    let mut clean = s.port();
    for &n in &ids {
        for a in 0..4u8 {
            clean
                .write_quadlet(n, ((a as u64 + 1) << 4) | 4, preload(n, a))
                .unwrap();
        }
        assert_eq!(
            clean.read_quadlet(n, 0x15).unwrap() & 0xFF_FFFF,
            preload(n, 0)
        );
    }
    let cfg = FaultConfig {
        seed: 0x5EED,
        loss: 0.10,
        duplicate: 0.10,
        reorder: 0.10,
        delay: 0.05,
        delay_by: Duration::from_millis(3),
        bit_flip: 0.05,
    };
    let mut port = Port::new(FaultInjector::new(s.transport(), cfg));
    port.set_timeout(Duration::from_millis(15));
    let (mut ok, mut exact, mut one_bit, mut timeouts, mut refused) =
        (0u32, 0u32, 0u32, 0u32, 0u32);
    for i in 0..1500u32 {
        let n = ids[(i % 4) as usize];
        let a = ((i / 4) % 4) as u8;
        let addr = ((a as u64 + 1) << 4) | 5;
        match port.read_quadlet(n, addr) {
            Ok(v) => {
                ok += 1;
                let v = v & 0xFF_FFFF;
                let want = preload(n, a);
                if v == want {
                    exact += 1;
                } else {
                    // Boards send zero CRCs over Ethernet (and the UDP checksum is 0), so a flipped
                    // data bit is undetectable by design; it must still be *this* transaction's
                    // value, never another board's or axis's.
                    assert_eq!(hamming(v, want), 1, "read {i}: got {v:#x}, want {want:#x}");
                    one_bit += 1;
                }
                for n2 in ids {
                    for a2 in 0..4u8 {
                        if (n2, a2) != (n, a) {
                            assert_ne!(v, preload(n2, a2), "foreign value accepted at read {i}");
                        }
                    }
                }
            }
            Err(Error::Timeout(_)) => timeouts += 1,
            // a flipped bit in the response code or a flipped drop flag: refused, not accepted
            Err(Error::Rcode(_)) | Err(Error::Dropped { .. }) => refused += 1,
            Err(e) => panic!("unexpected error {e:?}"),
        }
    }
    let st = *port.stats();
    let fs = port.transport().stats();
    println!("ok {ok} exact {exact} one-bit {one_bit} timeouts {timeouts} refused {refused}; port {st:?}; faults {fs:?}");
    assert!(ok > 1000, "most reads succeed despite faults ({ok})");
    assert!(timeouts > 50, "10 % loss shows up as timeouts ({timeouts})");
    assert!(
        st.rejected() > 25,
        "duplicates/reordered stale replies were seen and rejected"
    );
    assert!(fs.duplicated > 0 && fs.reordered > 0 && fs.dropped_rx + fs.dropped_tx > 0);
    // Corrupted requests are dropped by the boards' CRC check, not executed.
    assert!(mts_sim::boards::lock(&s.sim).rig().stats().bad_crc > 0);
}

#[test]
fn spoofed_responses_from_another_socket_are_rejected() {
    let s = SimRig::per_board(
        host::rig(&[0, 1], BoardKind::Qla, Topology::EthernetOnly),
        ClockMode::Wall,
    );
    let mut port = s.port();
    let target = port.transport().local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    // A rogue on another loopback address floods perfect-looking quadlet responses for every
    // transaction label, claiming to be node 0/1 with a forged value.
    let rogue = std::thread::spawn(move || {
        let sock = UdpSocket::bind("127.0.0.77:0").unwrap();
        let mut sent = 0u64;
        while !stop2.load(Ordering::Relaxed) {
            for tl in 0..64u8 {
                for node in [0u8, 1] {
                    let req =
                        Repr::request(0xFFD0, node_id(node), tl, Kind::QuadRead { offset: 0 });
                    let r = Repr::response_to(
                        &req,
                        node_id(node),
                        Kind::QuadResponse {
                            rcode: Rcode::Complete,
                            data: 0xDEAD_BEEF,
                        },
                    );
                    let mut b = [0u8; 28];
                    let n = r.emit(&mut b, CrcMode::Zero).unwrap();
                    let _ = sock.send_to(&b[..n + 8], target);
                    sent += 1;
                }
            }
            // One burst of 128 forgeries every 2 ms: a flood far faster than the reads, but one
            // the socket's receive buffer can hold on a loaded 2-core CI machine. (A denser flood
            // only makes the kernel drop the real reply too: a timeout, not an acceptance.)
            std::thread::sleep(Duration::from_millis(2));
        }
        sent
    });
    std::thread::sleep(Duration::from_millis(20));
    // A real reply the kernel dropped under the flood is a timeout; the read is retried. What
    // must never happen is a forged value coming back as the board's.
    let mut timeouts = 0u32;
    for i in 0..400u32 {
        let node = (i % 2) as u8;
        let mut attempt = 0;
        let v = loop {
            match port.read_quadlet(node, 0) {
                Ok(v) => break v,
                Err(Error::Timeout(_)) if attempt < 5 => {
                    attempt += 1;
                    timeouts += 1;
                }
                Err(e) => panic!("the real board's answer gets through (read {i}): {e:?}"),
            }
        };
        assert_ne!(v, 0xDEAD_BEEF, "spoofed value accepted");
        assert_eq!((v >> 24) & 0xF, node as u32);
    }
    assert!(
        timeouts < 200,
        "most reads answered first time under the flood ({timeouts} timeouts in 400 reads)"
    );
    stop.store(true, Ordering::Relaxed);
    let sent = rogue.join().unwrap();
    let st = port.stats();
    println!("rogue sent {sent}; {timeouts} timeouts retried; {st:?}");
    assert!(
        st.rejected_peer > 0,
        "spoofed packets were seen and rejected by peer address"
    );
}
