//! The pure codec of one full real-time cycle for 4 QLA boards (emit 4 block-read requests,
//! decode 4 prepared responses into per-axis state, encode the broadcast write), shared by the
//! criterion bench (`benches/rt_codec.rs`) and the allocation test (`tests/alloc_free.rs`).

use dvrk_driver::board::{
    rt::{encode_broadcast, BoardCommand, BoardState},
    BoardInfo,
};
use dvrk_driver::wire::{
    eth::Extra,
    packet::{self, node_id, Kind, Packet, Rcode, Repr},
    regs::{self, FpgaGen, HwVersion},
    rt::{RtLayout, RtReadRepr},
    CrcMode,
};

/// Bytes of one QLA real-time block read.
const BLOCK: u16 = 128;

/// Everything one cycle needs, prepared up front so that [`CodecCycle::run`] allocates nothing.
pub(crate) struct CodecCycle {
    pub(crate) boards: Vec<BoardInfo>,
    pub(crate) responses: Vec<[u8; 256]>,
    pub(crate) states: Vec<BoardState>,
    pub(crate) commands: Vec<BoardCommand>,
    pub(crate) tx: [u8; 512],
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

fn block_read(node: u8, tl: u8) -> Repr<'static> {
    Repr::request(
        node_id(node),
        0xFFD0,
        tl,
        Kind::BlockRead {
            offset: 0,
            len: BLOCK,
        },
    )
}

impl CodecCycle {
    /// Boards 0–3; board *i*'s axis *a* reads encoder count `1000 i + a`.
    pub(crate) fn qla4() -> Self {
        let boards: Vec<BoardInfo> = (0..4).map(qla_info).collect();
        let mut responses = vec![[0u8; 256]; 4];
        for (i, b) in boards.iter().enumerate() {
            let mut rr = RtReadRepr::zeroed(RtLayout::QLA);
            rr.status = (4 << 28) | ((b.board_id as u32) << 24);
            for a in 0..4 {
                rr.enc_position[a] = 0x80_0000 + 1000 * i as u32 + a as u32;
                rr.enc_period[a] = (1 << 30) | 1000;
                rr.adc[a] = 0x1234_8000;
            }
            let mut blk = [0u8; BLOCK as usize];
            rr.emit(&mut blk).unwrap();
            let req = block_read(b.node, i as u8);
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
        let states = boards
            .iter()
            .map(|b| BoardState::new(b.board_id, b.layout))
            .collect();
        Self {
            boards,
            responses,
            states,
            commands: vec![BoardCommand::default(); 4],
            tx: [0; 512],
        }
    }

    /// One cycle; returns the length of the broadcast write's data (96 bytes for 4 QLAs).
    pub(crate) fn run(&mut self) -> usize {
        for (i, b) in self.boards.iter().enumerate() {
            block_read(b.node, i as u8)
                .emit(&mut self.tx[2..], CrcMode::Full)
                .unwrap();
            let p = Packet::new_checked(std::hint::black_box(&self.responses[i][..])).unwrap();
            self.states[i].decode(b.layout, p.data()).unwrap();
            for a in 0..4 {
                self.commands[i].set_dac(a, 0x8000 + a as u16);
                self.commands[i].set_amp(a, true);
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
        let mut p = packet::emit_block_header(&mut self.tx[2..], &hdr, 96).unwrap();
        let n = encode_broadcast(&self.boards, &self.commands, p.data_mut()).unwrap();
        p.fill_crc(CrcMode::Full);
        n
    }
}
