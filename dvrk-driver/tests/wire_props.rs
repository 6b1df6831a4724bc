//! Property tests of the wire layer: arbitrary bytes never panic a decoder, and
//! `parse(emit(x)) == x` for every packet type.

use dvrk_driver::wire::{
    eth::{split_request, split_response, ControlWord, Extra, Frame, FrameRepr},
    packet::{Kind, Packet, Rcode, Repr},
    rt::{
        BroadcastQuery, HubBuffer, HubHeader, RtFormat, RtLayout, RtRead, RtReadRepr,
        RtWriteBlocks, RtWriteRepr, MAX_MOTORS,
    },
    CrcMode,
};
use proptest::prelude::*;

fn layouts() -> impl Strategy<Value = RtLayout> {
    prop_oneof![
        Just(RtLayout::QLA),
        Just(RtLayout::DQLA),
        Just(RtLayout::QLA_REV7),
        Just(RtLayout::new(RtFormat::Rev8, 10, 7).unwrap()),
    ]
}

fn rcode() -> impl Strategy<Value = Rcode> {
    prop_oneof![
        Just(Rcode::Complete),
        Just(Rcode::AddressError),
        Just(Rcode::DataError),
        (0u8..16).prop_map(Rcode::from),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn decoders_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        if let Ok(p) = Packet::new_checked(&bytes[..]) {
            let _ = p.verify_crc();
            let _ = p.data();
            let _ = p.total_len();
            let _ = Repr::parse(&p, CrcMode::Full);
            let _ = Repr::parse(&p, CrcMode::Zero);
        }
        let _ = split_request(&bytes);
        let _ = split_response(&bytes);
        if let Ok(f) = Frame::new_checked(&bytes[..]) {
            let _ = f.payload();
            let _ = FrameRepr::parse(&f);
        }
        for l in [RtLayout::QLA, RtLayout::DQLA, RtLayout::QLA_REV7] {
            if let Ok(v) = RtRead::new_checked(&bytes[..], l) {
                let _ = RtReadRepr::parse(&v);
            }
        }
        for f in [RtFormat::Rev7, RtFormat::Rev8] {
            for b in RtWriteBlocks::new(f, &bytes).take(64) {
                let _ = b;
            }
            if let Ok(h) = HubBuffer::new_checked(f, &bytes) {
                for e in h.entries().take(64).flatten() {
                    let _ = e.board_id();
                }
            }
        }
    }

    #[test]
    fn packet_roundtrip(
        dest in any::<u16>(), src in any::<u16>(), tl in 0u8..64, pri in 0u8..16,
        offset in 0u64..(1 << 48), q in any::<u32>(), len in any::<u16>(),
        data in proptest::collection::vec(any::<u8>(), 0..300),
        rc in rcode(), which in 0usize..7, crc_full in any::<bool>(),
    ) {
        let kind = match which {
            0 => Kind::QuadRead { offset },
            1 => Kind::QuadWrite { offset, data: q },
            2 => Kind::BlockRead { offset, len },
            3 => Kind::BlockWrite { offset, data: &data },
            4 => Kind::WriteResponse { rcode: rc },
            5 => Kind::QuadResponse { rcode: rc, data: q },
            _ => Kind::BlockResponse { rcode: rc, data: &data },
        };
        let r = Repr { dest_id: dest, src_id: src, tl, priority: pri, kind };
        let mode = if crc_full { CrcMode::Full } else { CrcMode::Zero };
        let mut buf = vec![0u8; r.buffer_len()];
        prop_assert_eq!(r.emit(&mut buf, mode).unwrap(), r.buffer_len());
        let p = Packet::new_checked(&buf[..]).unwrap();
        prop_assert_eq!(p.total_len(), r.buffer_len());
        prop_assert_eq!(Repr::parse(&p, mode).unwrap(), r);
        if crc_full {
            // any single bit flip in a CRC-covered byte is caught
            let i = (q as usize) % buf.len();
            let mut bad = buf.clone();
            bad[i] ^= 1 << (len % 8);
            if let Ok(p2) = Packet::new_checked(&bad[..]) {
                if p2.tcode() == p.tcode() && p2.total_len() == p.total_len() {
                    prop_assert!(Repr::parse(&p2, CrcMode::Full).is_err());
                }
            }
        }
    }

    #[test]
    fn eth_roundtrip(flags in any::<u8>(), g in any::<u8>(), d in any::<u8>(), e in any::<u8>(),
                     t1 in any::<u16>(), t2 in any::<u16>(), len in 0u16..0x400) {
        let x = Extra { flags, fw_bus_generation: g, debug_count: d, packet_error_count: e,
                        receive_time: t1, total_time: t2 };
        let mut b = [0u8; 8];
        x.emit(&mut b).unwrap();
        prop_assert_eq!(Extra::parse(&b).unwrap(), x);
        let c = ControlWord { flags, fw_bus_generation: g };
        let mut cb = [0u8; 2];
        c.emit(&mut cb).unwrap();
        prop_assert_eq!(ControlWord::parse(&cb).unwrap(), c);
        let fr = FrameRepr { dst: [flags; 6], src: [g; 6], length: len };
        let mut fb = vec![0u8; fr.buffer_len()];
        fr.emit(&mut fb).unwrap();
        prop_assert_eq!(FrameRepr::parse(&Frame::new_checked(&fb[..]).unwrap()), fr);
    }

    #[test]
    fn rt_read_roundtrip(l in layouts(), words in proptest::collection::vec(any::<u32>(), 70)) {
        let mut bytes = vec![0u8; l.read_len()];
        for (i, w) in words.iter().take(l.read_quadlets()).enumerate() {
            bytes[4 * i..4 * i + 4].copy_from_slice(&w.to_be_bytes());
        }
        let r = RtReadRepr::parse_bytes(&bytes, l).unwrap();
        let mut out = vec![0u8; r.buffer_len()];
        r.emit(&mut out).unwrap();
        prop_assert_eq!(&out, &bytes);
        prop_assert_eq!(RtReadRepr::parse_bytes(&out, l).unwrap(), r);
    }

    #[test]
    fn rt_write_roundtrip(l in layouts(), id in 0u8..16, dacs in proptest::collection::vec(any::<u32>(), MAX_MOTORS), control in any::<u32>()) {
        let mut r = RtWriteRepr::idle(l, id);
        for (i, d) in dacs.iter().enumerate().take(l.motors as usize) {
            r.dac[i] = *d;
            if l.format == RtFormat::Rev7 {
                r.dac[i] = (r.dac[i] & !0x0F00_0000) | (u32::from(id) << 24);
            }
        }
        r.control = control;
        let mut b = vec![0u8; r.buffer_len()];
        r.emit(&mut b).unwrap();
        let mut p = RtWriteRepr::parse(l.format, &b).unwrap();
        if l.format == RtFormat::Rev8 {
            // encoder count is not carried by the write; the parse assumes E = M
            p.layout.encoders = l.encoders;
        }
        prop_assert_eq!(p, r);
    }

    #[test]
    fn hub_header_and_query_roundtrip(size in 2u8..=255, seq in any::<u16>(), mm in any::<bool>(), t in 0u16..0x8000) {
        let h = HubHeader { size_quadlets: size, sequence: seq & 0xFF, seq_mismatch: mm, update_time: t };
        prop_assert_eq!(HubHeader::from_quadlet(RtFormat::Rev8, h.to_quadlet(RtFormat::Rev8)), h);
        let q = BroadcastQuery { sequence: seq, board_mask: t };
        prop_assert_eq!(BroadcastQuery::from_quadlet(q.to_quadlet()), q);
    }
}
