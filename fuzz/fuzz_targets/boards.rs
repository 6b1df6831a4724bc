//! The simulated boards' request handler (`mts_sim::boards::Rig::handle`): any sequence of
//! datagrams, at any of the rig's addresses (or a board that is not there, or broadcast), at
//! any times: never panics, every answer fits the response buffer and is a well-formed
//! response, and after every datagram each board's registers stay within their defined values
//! (`Rig::check_invariants`).
//!
//! Input: byte 0 chooses the rig (bit 0 bridge topology, bit 1 CRC checking off, bit 2 a DQLA
//! as the second board, bit 3 make every datagram's CRCs valid so that it reaches the board
//! logic); then records `[arrival][dt][len][len bytes]` (arrival 0xFF = broadcast, else board
//! `arrival & 0xF`; dt in units of 50 µs).
#![no_main]
use dvrk_driver::wire::crc::crc32_bzip2;
use dvrk_driver::wire::eth::{split_response, EXTRA_LEN};
use libfuzzer_sys::fuzz_target;
use mts_sim::boards::{Arrival, BoardConfig, BoardKind, Rig, RigConfig};
use std::time::Duration;

/// Recompute the header CRC (and the data CRC of a block write) of a request payload
/// (2-byte control word, then the 1394 packet) in place.
fn fix_crcs(p: &mut [u8]) {
    if p.len() < 2 + 16 {
        return;
    }
    let tcode = p[2 + 3] >> 4;
    let hq = match tcode {
        4 => 3, // quadlet read: 3 header quadlets + CRC
        0 | 1 | 5 => 4,
        _ => return,
    };
    let h = 2 + 4 * hq;
    if p.len() < h + 4 {
        return;
    }
    let c = crc32_bzip2(&p[2..h]).to_be_bytes();
    p[h..h + 4].copy_from_slice(&c);
    if tcode == 1 {
        let len = u16::from_be_bytes([p[2 + 12], p[2 + 13]]) as usize;
        let d = h + 4;
        if p.len() >= d + len + 4 {
            let c = crc32_bzip2(&p[d..d + len]).to_be_bytes();
            p[d + len..d + len + 4].copy_from_slice(&c);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&cfg, mut rest)) = data.split_first() else {
        return;
    };
    let second = if cfg & 4 != 0 {
        BoardKind::Dqla
    } else {
        BoardKind::Qla
    };
    let boards = vec![
        BoardConfig::new(6, BoardKind::Qla),
        BoardConfig::new(7, second),
    ];
    let mut rc = if cfg & 1 != 0 {
        RigConfig::bridge(boards)
    } else {
        RigConfig::ethernet_only(boards)
    };
    rc.check_crc = cfg & 2 == 0;
    let mut rig = Rig::new(rc).expect("valid rig");
    let mut now = Duration::ZERO;
    let mut buf = [0u8; 4096];
    while rest.len() >= 3 {
        let (arrival, dt, len) = (rest[0], rest[1], rest[2] as usize);
        rest = &rest[3..];
        let n = len.min(rest.len());
        let p = &mut buf[..n];
        p.copy_from_slice(&rest[..n]);
        rest = &rest[n..];
        if cfg & 8 != 0 {
            fix_crcs(p);
        }
        now += Duration::from_micros(50 * dt as u64);
        let at = if arrival == 0xFF {
            Arrival::Broadcast
        } else {
            Arrival::Board(arrival & 0xF)
        };
        if let Some(r) = rig.handle(at, p, now) {
            assert!(r.len() >= EXTRA_LEN, "answer shorter than the extra bytes");
            if r.len() > EXTRA_LEN {
                assert!(split_response(r).is_ok(), "malformed answer {r:02x?}");
            }
        }
        if let Err(e) = rig.check_invariants() {
            panic!("after datagram {p:02x?} at {now:?}: {e}");
        }
    }
});
