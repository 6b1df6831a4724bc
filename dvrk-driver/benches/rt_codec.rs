//! Encode + decode of one full real-time cycle for 4 QLA boards (target ≤ 1 µs), and the same
//! cycle through `RtController` over the in-memory transport with a fake board set.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};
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
use std::hint::black_box;

fn codec(c: &mut Criterion) {
    let boards: Vec<BoardInfo> = (0..4u8)
        .map(|id| BoardInfo {
            board_id: id,
            node: id,
            hw: HwVersion::Qla1,
            firmware: 9,
            fpga: FpgaGen::V3,
            git: 0,
            layout: RtLayout::QLA,
        })
        .collect();
    let mut responses = vec![[0u8; 256]; 4];
    for (i, b) in boards.iter().enumerate() {
        let mut rr = RtReadRepr::zeroed(RtLayout::QLA);
        rr.status = (4 << 28) | ((b.board_id as u32) << 24);
        for a in 0..4 {
            rr.enc_position[a] = 0x80_0000 + 1000 * i as u32 + a as u32;
            rr.enc_period[a] = (1 << 30) | 1000;
            rr.adc[a] = 0x1234_8000;
        }
        let mut blk = [0u8; 128];
        rr.emit(&mut blk).unwrap();
        let req = Repr::request(
            node_id(b.node),
            0xFFD0,
            1,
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
    c.bench_function("rt_cycle_codec_4qla", |bch| {
        bch.iter(|| {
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
                let p = Packet::new_checked(black_box(&responses[i][..])).unwrap();
                states[i].decode(b.layout, p.data()).unwrap();
                for a in 0..4 {
                    commands[i].set_dac(a, 0x8000 + a as u16);
                    commands[i].set_amp(a, true);
                }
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
            let mut p = packet::emit_block_header(&mut tx[2..], &hdr, 96).unwrap();
            encode_broadcast(&boards, &commands, p.data_mut()).unwrap();
            p.fill_crc(CrcMode::Full);
            black_box(&tx);
            black_box(&states);
        })
    });

    for proto in [
        RtProtocol::SequentialReadWrite,
        RtProtocol::SequentialReadBroadcastWrite,
        RtProtocol::BroadcastQueryReadWrite,
    ] {
        let mut port = Port::new(MemTransport::new(common::FakeBoards::qla(&[0, 1, 2, 3], 9)));
        let d = board::discover(&mut port, &DiscoverOptions::default()).unwrap();
        let mut ctl = RtController::new(&d, proto).unwrap();
        c.bench_function(&format!("rt_cycle_mem_4qla_{proto:?}"), |bch| {
            bch.iter(|| ctl.cycle(&mut port).unwrap())
        });
    }
}

criterion_group!(benches, codec);
criterion_main!(benches);
