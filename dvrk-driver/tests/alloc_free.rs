//! Proof that one full real-time cycle for 4 QLA boards allocates nothing: the pure codec
//! (emit 4 block-read requests, decode 4 responses into per-axis state, encode the broadcast
//! write) and the whole `RtController` cycle over the in-memory transport after warm-up.
#![allow(unsafe_code)]

mod common;

use common::FakeBoards;
use dvrk_driver::board::{
    self,
    rt::{encode_broadcast, BoardCommand, BoardState, RtController, RtProtocol},
    BoardInfo, DiscoverOptions,
};
use dvrk_driver::transport::{mem::MemTransport, Port};
use dvrk_driver::wire::{
    eth::Extra,
    packet::{self, node_id, Kind, Packet, Rcode, Repr},
    regs::{self, FpgaGen, HwVersion},
    rt::{RtLayout, RtReadRepr},
    CrcMode,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static COUNTING: AtomicBool = AtomicBool::new(false);

// SAFETY: defers every operation to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    let r = f();
    COUNTING.store(false, Ordering::SeqCst);
    (r, ALLOCS.load(Ordering::SeqCst))
}

fn qla_info(id: u8) -> BoardInfo {
    BoardInfo {
        board_id: id,
        node: id,
        hw: HwVersion::Qla1,
        firmware: 9,
        fpga: FpgaGen::V3,
        git: 0,
        layout: RtLayout::QLA,
    }
}

#[test]
fn codec_cycle_for_4_qla_boards_allocates_nothing() {
    let _g = SERIAL.lock().unwrap();
    let boards: Vec<BoardInfo> = (0..4).map(qla_info).collect();
    // board-side responses, prepared up front
    let mut responses = vec![[0u8; 256]; 4];
    for (i, b) in boards.iter().enumerate() {
        let mut rr = RtReadRepr::zeroed(RtLayout::QLA);
        rr.status = (4 << 28) | ((b.board_id as u32) << 24);
        rr.enc_position[0] = 0x80_0000 + 1000 * i as u32;
        rr.enc_period[0] = (1 << 30) | 1000;
        let mut blk = [0u8; 128];
        rr.emit(&mut blk).unwrap();
        let req = Repr::request(
            node_id(b.node),
            0xFFD0,
            i as u8,
            Kind::BlockRead {
                offset: 0,
                len: 128,
            },
        );
        let resp = Repr::response_to(
            &req,
            node_id(b.node),
            Kind::BlockResponse {
                rcode: Rcode::Complete,
                data: &blk,
            },
        );
        let n = resp.emit(&mut responses[i], CrcMode::Zero).unwrap();
        Extra::default().emit(&mut responses[i][n..]).unwrap();
    }
    let mut states: Vec<BoardState> = boards
        .iter()
        .map(|b| BoardState::new(b.board_id, b.layout))
        .collect();
    let mut commands = vec![BoardCommand::default(); 4];
    let mut tx = [0u8; 512];
    let ((), allocs) = count(|| {
        for (i, b) in boards.iter().enumerate() {
            let req = Repr::request(
                node_id(b.node),
                0xFFD0,
                i as u8,
                Kind::BlockRead {
                    offset: 0,
                    len: 128,
                },
            );
            req.emit(&mut tx[2..], CrcMode::Full).unwrap();
            let p = Packet::new_checked(&responses[i][..]).unwrap();
            assert_eq!(p.data().len(), 128);
            states[i].decode(b.layout, p.data()).unwrap();
            commands[i].set_dac(0, 0x8000 + i as u16);
        }
        let hdr = Repr::request(
            node_id(63),
            0xFFD0,
            9,
            Kind::BlockWrite {
                offset: regs::BROADCAST_WRITE,
                data: &[],
            },
        );
        let mut p = packet::emit_block_header(&mut tx[2..], &hdr, 4 * 24).unwrap();
        let n = encode_broadcast(&boards, &commands, p.data_mut()).unwrap();
        assert_eq!(n, 96);
        p.fill_crc(CrcMode::Full);
    });
    assert_eq!(allocs, 0, "allocations in the codec cycle");
    assert_eq!(states[3].axes[0].encoder, 3000);
}

#[test]
fn controller_cycle_over_mem_transport_allocates_nothing_after_warmup() {
    let _g = SERIAL.lock().unwrap();
    for proto in [
        RtProtocol::SequentialReadWrite,
        RtProtocol::SequentialReadBroadcastWrite,
        RtProtocol::BroadcastQueryReadWrite,
    ] {
        let mut port = Port::new(MemTransport::new(FakeBoards::qla(&[0, 1, 2, 3], 9)));
        let d = board::discover(&mut port, &DiscoverOptions::default()).unwrap();
        let mut ctl = RtController::new(&d, proto).unwrap();
        for _ in 0..3 {
            ctl.cycle(&mut port).unwrap(); // warm-up: reply buffers are recycled afterwards
        }
        let (r, allocs) = count(|| {
            for k in 0..10u16 {
                for c in ctl.commands_mut() {
                    c.set_dac(0, 0x8000 + k);
                }
                ctl.cycle(&mut port)?;
            }
            Ok::<(), board::Error>(())
        });
        r.unwrap();
        assert_eq!(allocs, 0, "{proto:?}: allocations in 10 cycles");
        assert_eq!(ctl.stats().cycles, 13);
    }
}
