//! A tiny fake board set for tests (the real simulated boards live in `mts-sim`): Rev 9 (or
//! Rev 7) QLA boards, FPGA V3, Ethernet-only, answering over a `MemTransport`. It does not
//! allocate while serving.
#![allow(dead_code)]

pub(crate) mod cycle;

use dvrk_driver::transport::{mem::Responder, Dest, PeerAddr};
use dvrk_driver::wire::{
    eth::{self, Extra},
    packet::{node_id, node_of, Kind, Rcode, Repr, BROADCAST_NODE},
    regs::{self, status, Address, BoardReg, HwVersion},
    rt::{BroadcastQuery, RtLayout, RtReadRepr, RtWriteBlocks, RtWriteRepr},
    CrcMode,
};

pub(crate) struct FakeBoard {
    pub id: u8,
    pub layout: RtLayout,
    pub firmware: u32,
    pub status: u32,
    pub watchdog: u32,
    pub encoder: [u32; 4],
    pub last_write: Option<RtWriteRepr>,
    pub writes: u64,
    pub reads: u64,
}

pub(crate) struct FakeBoards {
    pub boards: Vec<FakeBoard>,
    pub hub: usize,
    /// answer as this board id regardless of address (to test WrongBoard)
    pub impostor: Option<u8>,
    out: Vec<u8>,
    blk: Vec<u8>,
}

impl FakeBoards {
    pub(crate) fn qla(ids: &[u8], firmware: u32) -> Self {
        let layout = if firmware >= 8 {
            RtLayout::QLA
        } else {
            RtLayout::QLA_REV7
        };
        Self {
            boards: ids
                .iter()
                .map(|&id| FakeBoard {
                    id,
                    layout,
                    firmware,
                    status: (4 << 28) | ((id as u32) << 24) | status::MV_GOOD,
                    watchdog: regs::WATCHDOG_DEFAULT,
                    encoder: [
                        0x80_0000 + 10 * id as u32,
                        0x80_0000 - 5,
                        0x80_0000,
                        0x80_0000,
                    ],
                    last_write: None,
                    writes: 0,
                    reads: 0,
                })
                .collect(),
            hub: 0,
            impostor: None,
            out: vec![0; 4096],
            blk: vec![0; 4096],
        }
    }

    fn rt_block(b: &FakeBoard, out: &mut [u8]) -> usize {
        let mut r = RtReadRepr::zeroed(b.layout);
        r.timestamp = 49_151;
        r.status = b.status;
        r.digital_inputs = 0b0001; // home on axis 0
        r.temperature = 0x5060;
        for i in 0..4 {
            r.adc[i] = (0x1234 + i as u32) << 16 | (0x8000 + i as u32);
            r.enc_position[i] = b.encoder[i];
            r.enc_period[i] = (1 << 30) | 49_152; // 4 kcounts/s forward
            r.motor_status[i] = if b.status & (1 << (8 + i)) != 0 {
                1 << 29
            } else {
                0
            };
        }
        r.emit(out).unwrap()
    }

    fn reply_q(
        &mut self,
        req: &Repr,
        peer: u8,
        src: u8,
        data: u32,
        reply: &mut dyn FnMut(PeerAddr, &[u8]),
    ) {
        let resp = Repr::response_to(
            req,
            node_id(src),
            Kind::QuadResponse {
                rcode: Rcode::Complete,
                data,
            },
        );
        let n = resp.emit(&mut self.out, CrcMode::Zero).unwrap();
        Extra::default().emit(&mut self.out[n..]).unwrap();
        reply(PeerAddr::Node(peer), &self.out[..n + 8]);
    }

    fn reply_b(&mut self, req: &Repr, src: u8, len: usize, reply: &mut dyn FnMut(PeerAddr, &[u8])) {
        let resp = Repr::response_to(
            req,
            node_id(src),
            Kind::BlockResponse {
                rcode: Rcode::Complete,
                data: &self.blk[..len],
            },
        );
        let n = resp.emit(&mut self.out, CrcMode::Zero).unwrap();
        Extra::default().emit(&mut self.out[n..]).unwrap();
        reply(PeerAddr::Node(src), &self.out[..n + 8]);
    }

    fn apply_status_write(b: &mut FakeBoard, v: u32) {
        if v & status::POWER_MASK != 0 {
            if v & status::POWER_ENABLE != 0 {
                b.status |= status::POWER_ENABLE;
            } else {
                b.status &= !status::POWER_ENABLE;
            }
        }
        let mask = (v >> 8) & 0xF;
        b.status = (b.status & !(mask << 8)) | ((v & mask) << 8);
    }
}

impl Responder for FakeBoards {
    fn handle(&mut self, dest: Dest, payload: &[u8], reply: &mut dyn FnMut(PeerAddr, &[u8])) {
        let Ok((_cw, pkt)) = eth::split_request(payload) else {
            return;
        };
        let Ok(req) = Repr::parse_bytes(pkt, CrcMode::Full) else {
            return;
        };
        if self.boards.is_empty() {
            return;
        }
        let node = node_of(req.dest_id);
        let targets: Option<usize> = match dest {
            Dest::Node(n) => self.boards.iter().position(|b| b.id == n),
            _ => None,
        };
        if let Some(i) = targets {
            if node != self.boards[i].id {
                return;
            }
        }
        match req.kind {
            Kind::QuadRead { offset } => {
                let i = if node == BROADCAST_NODE {
                    Some(self.hub)
                } else {
                    targets
                };
                let Some(i) = i else { return };
                let b = &self.boards[i];
                let v = match Address::decode(offset as u16) {
                    Address::Board(BoardReg::Status) => b.status,
                    Address::Board(BoardReg::HwVersion) => HwVersion::QLA1,
                    Address::Board(BoardReg::FwVersion) => b.firmware,
                    Address::Board(BoardReg::EthStatus) => 0x4000_A0A0,
                    Address::Board(BoardReg::GitDescription) => 0xABCD_0000,
                    Address::Board(BoardReg::Watchdog) => b.watchdog,
                    _ => 0,
                };
                let (peer, src) = (b.id, self.impostor.unwrap_or(b.id));
                self.reply_q(&req, peer, src, v, reply);
            }
            Kind::BlockRead { offset: 0, len } => {
                let Some(i) = targets else { return };
                self.boards[i].reads += 1;
                let mut blk = std::mem::take(&mut self.blk);
                let mut n = Self::rt_block(&self.boards[i], &mut blk);
                if let Some(fake) = self.impostor {
                    blk[4] = (blk[4] & 0xF0) | fake;
                }
                n = n.min(len as usize);
                self.blk = blk;
                self.reply_b(&req, self.boards[i].id, n, reply);
            }
            Kind::QuadWrite { offset, data } => {
                if offset == regs::BROADCAST_QUERY {
                    // Ethernet-only: the hub sends the whole hub buffer with the query's tl
                    let q = BroadcastQuery::from_quadlet(data);
                    let mut blk = std::mem::take(&mut self.blk);
                    let mut at = 0;
                    let mut tmp = [0u8; 512];
                    for b in &self.boards {
                        if q.board_mask & (1 << b.id) == 0 {
                            continue;
                        }
                        let n = Self::rt_block(b, &mut tmp);
                        at += dvrk_driver::wire::rt::emit_hub_entry(
                            b.layout.format,
                            &mut blk[at..],
                            q.sequence,
                            false,
                            100,
                            &tmp[..n],
                        )
                        .unwrap();
                    }
                    blk[at..at + 4].copy_from_slice(&0u32.to_be_bytes());
                    at += 4;
                    self.blk = blk;
                    let hub = self.boards[self.hub].id;
                    self.reply_b(&req, hub, at, reply);
                    return;
                }
                let target_id = targets.map(|i| self.boards[i].id);
                for b in self.boards.iter_mut() {
                    if target_id.is_some_and(|t| t != b.id) {
                        continue;
                    }
                    match Address::decode(offset as u16) {
                        Address::Board(BoardReg::Status) => Self::apply_status_write(b, data),
                        Address::Board(BoardReg::Watchdog) => b.watchdog = data,
                        _ => {}
                    }
                }
            }
            Kind::BlockWrite { offset, data } => {
                let target_id = targets.map(|i| self.boards[i].id);
                for b in self.boards.iter_mut() {
                    let mine = match target_id {
                        Some(t) => t == b.id,
                        None => offset == regs::BROADCAST_WRITE,
                    };
                    if !mine {
                        continue;
                    }
                    let w = if offset == regs::BROADCAST_WRITE {
                        RtWriteBlocks::find(b.layout.format, data, b.id)
                            .ok()
                            .flatten()
                    } else {
                        RtWriteRepr::parse(b.layout.format, data).ok()
                    };
                    if let Some(w) = w {
                        b.writes += 1;
                        b.last_write = Some(w);
                    }
                }
            }
            _ => {}
        }
    }
}
