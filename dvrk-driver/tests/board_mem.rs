//! The board layer against a tiny fake board over the in-memory transport: discovery, register
//! access, the three real-time protocols, decode, commands, errors, and response matching.

mod common;

use common::FakeBoards;
use dvrk_driver::board::port::Port;
use dvrk_driver::board::{
    self,
    rt::{RtController, RtProtocol},
    DiscoverOptions, Error,
};
use dvrk_driver::transport::{mem::MemTransport, PeerAddr, Topology};
use dvrk_driver::wire::{
    eth::Extra,
    packet::{node_id, Kind, Rcode, Repr},
    regs::{dac, FpgaGen, HwVersion},
    rt::RtLayout,
    CrcMode,
};

fn port(ids: &[u8], fw: u32) -> Port<MemTransport<FakeBoards>> {
    Port::new(MemTransport::new(FakeBoards::qla(ids, fw)))
}

fn opts() -> DiscoverOptions {
    DiscoverOptions {
        max_node: 15,
        ..DiscoverOptions::default()
    }
}

#[test]
fn discovery_finds_boards_in_id_order() {
    let mut p = port(&[3, 1, 2, 0], 9);
    let d = board::discover(&mut p, &opts()).unwrap();
    assert_eq!(d.topology, Topology::EthernetOnly);
    assert_eq!(d.hub_board, Some(3));
    let ids: Vec<u8> = d.boards.iter().map(|b| b.board_id).collect();
    assert_eq!(ids, vec![0, 1, 2, 3]);
    for b in &d.boards {
        assert_eq!(b.hw, HwVersion::Qla1);
        assert_eq!(b.firmware, 9);
        assert_eq!(b.fpga, FpgaGen::V3);
        assert_eq!(b.layout, RtLayout::QLA);
        assert_eq!(b.node, b.board_id);
    }
    // 12 silent nodes cost one timeout each, counted
    assert!(p.stats().timeouts >= 12);
}

#[test]
fn rev7_selects_bridge() {
    let mut p = port(&[0, 1], 7);
    let d = board::discover(&mut p, &opts()).unwrap();
    assert_eq!(d.topology, Topology::Bridge { hub: None });
    assert_eq!(d.boards[0].layout, RtLayout::QLA_REV7);
}

#[test]
fn old_firmware_is_rejected() {
    let mut p = port(&[0], 6);
    match board::discover(&mut p, &opts()) {
        Err(Error::FirmwareUnsupported { rev: 6 }) => {}
        other => panic!("expected FirmwareUnsupported, got {other:?}"),
    }
}

#[test]
fn impostor_is_wrong_board() {
    let mut p = port(&[2], 9);
    p.transport_mut().responder_mut().impostor = Some(5);
    // the impostor answers with src node 5: the port rejects it (source node), so a timeout
    assert!(matches!(
        board::read_reg(&mut p, 2, 4),
        Err(Error::Timeout { node: 2 })
    ));
    assert!(p.stats().rejected_node >= 1);
}

#[test]
fn no_boards() {
    let mut p = port(&[], 9);
    assert!(matches!(
        board::discover(&mut p, &opts()),
        Err(Error::NoBoards)
    ));
}

fn run_protocol(proto: RtProtocol) {
    let mut p = port(&[0, 1, 2, 3], 9);
    let d = board::discover(&mut p, &opts()).unwrap();
    let mut ctl = RtController::new(&d, proto).unwrap();
    ctl.read(&mut p).unwrap();
    for (i, s) in ctl.states().iter().enumerate() {
        assert!(s.valid);
        assert_eq!(s.board_id, i as u8);
        assert_eq!(s.axes[0].encoder, 10 * i as i32);
        assert_eq!(s.axes[1].encoder, -5);
        assert_eq!(s.axes[2].pot, 0x1236);
        assert_eq!(s.axes[3].current, 0x8003);
        assert!(s.axes[0].home && !s.axes[1].home);
        assert!(
            (s.axes[0].velocity - 4000.0).abs() < 1e-9,
            "{}",
            s.axes[0].velocity
        );
        assert_eq!(s.temperature[0], 0x50);
        assert!((s.timestamp_s() - 1e-3).abs() < 1e-9);
    }
    let c = ctl.command_mut(2).unwrap();
    c.set_dac(1, 0x9000);
    c.set_amp(1, true);
    ctl.write(&mut p).unwrap();
    let fb = p.transport().responder();
    let w = fb.boards[2].last_write.expect("board 2 got a write");
    assert_eq!(dac::setpoint(w.dac[1]), 0x9000);
    assert!(dac::is_valid(w.dac[1]));
    assert_eq!(dac::amp_request(w.dac[1]), Some(true));
    assert!(!dac::is_valid(w.dac[0]));
    for b in &fb.boards {
        assert_eq!(b.writes, 1, "board {} written once", b.id);
    }
    // commands are consumed: the next write carries no valid setpoint
    ctl.cycle(&mut p).unwrap();
    let w = p.transport().responder().boards[2].last_write.unwrap();
    assert!(!dac::is_valid(w.dac[1]));
    assert_eq!(ctl.stats().cycles, 2);
}

#[test]
fn protocol_srw() {
    run_protocol(RtProtocol::SequentialReadWrite);
}

#[test]
fn protocol_srbw() {
    run_protocol(RtProtocol::SequentialReadBroadcastWrite);
}

#[test]
fn protocol_bqrw() {
    run_protocol(RtProtocol::BroadcastQueryReadWrite);
}

#[test]
fn power_amp_watchdog_writes() {
    let mut p = port(&[0], 9);
    board::set_power(&mut p, 0, true).unwrap();
    board::set_amps(&mut p, 0, 0b0101, true).unwrap();
    board::set_watchdog(&mut p, 0, std::time::Duration::from_millis(30)).unwrap();
    let b = &p.transport().responder().boards[0];
    assert!(b.status & (1 << 18) != 0);
    assert_eq!((b.status >> 8) & 0xF, 0b0101);
    assert_eq!(b.watchdog, 5760); // 30 ms / 5.2083 µs
    assert_eq!(board::read_reg(&mut p, 0, 3).unwrap(), 5760);
}

#[test]
fn stale_and_spoofed_responses_are_rejected_and_counted() {
    let mut p = port(&[0], 9);
    // queue a spoofed response with a plausible tl (the next one) from another peer, and a
    // stale one (old tl) from the right peer
    let mk = |tl: u8, src: u8| {
        let req = Repr::request(node_id(src), 0xFFD0, tl, Kind::QuadRead { offset: 4 });
        let resp = Repr::response_to(
            &req,
            node_id(src),
            Kind::QuadResponse {
                rcode: Rcode::Complete,
                data: 0xDEAD_BEEF,
            },
        );
        let mut b = [0u8; 28];
        let n = resp.emit(&mut b, CrcMode::Zero).unwrap();
        Extra::default().emit(&mut b[n..]).unwrap();
        b
    };
    p.transport_mut().inject(PeerAddr::Node(7), &mk(1, 0));
    p.transport_mut().inject(PeerAddr::Node(0), &mk(40, 0));
    let v = board::read_reg(&mut p, 0, 4).unwrap();
    assert_eq!(v, HwVersion::QLA1);
    assert_eq!(p.stats().rejected_peer, 1);
    assert_eq!(p.stats().rejected_tl, 1);
    assert_eq!(p.stats().accepted, 1);
}

#[test]
fn mixed_firmware_refuses_broadcast() {
    let mut p = port(&[0, 1], 9);
    let mut d = board::discover(&mut p, &opts()).unwrap();
    d.boards[1].layout = RtLayout::QLA_REV7;
    assert!(matches!(
        RtController::new(&d, RtProtocol::SequentialReadBroadcastWrite),
        Err(Error::MixedFirmware { .. })
    ));
    assert!(RtController::new(&d, RtProtocol::SequentialReadWrite).is_ok());
}

#[test]
fn block_from_other_board_is_wrong_board() {
    let mut p = port(&[1], 9);
    let d = board::discover(&mut p, &opts()).unwrap();
    let mut ctl = RtController::new(&d, RtProtocol::SequentialReadWrite).unwrap();
    // the block's status now claims board 4
    p.transport_mut().responder_mut().impostor = Some(4);
    match ctl.read(&mut p) {
        Err(Error::WrongBoard {
            expected: 1,
            got: 4,
        }) => {}
        other => panic!("expected WrongBoard, got {other:?}"),
    }
    assert!(!ctl.states()[0].valid);
    assert_eq!(ctl.stats().read_errors, 1);
}
