//! Real-time block read (all layouts), block write walk (Rev 7/8), hub buffer and the board
//! layer's per-axis decode: never panic; read blocks roundtrip.
#![no_main]
use dvrk_driver::board::rt::BoardState;
use dvrk_driver::wire::rt::{HubBuffer, RtFormat, RtLayout, RtRead, RtReadRepr, RtWriteBlocks};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let layouts = [
        RtLayout::QLA,
        RtLayout::DQLA,
        RtLayout::QLA_REV7,
        RtLayout::new(RtFormat::Rev8, 10, 7).unwrap(),
    ];
    for l in layouts {
        if let Ok(v) = RtRead::new_checked(data, l) {
            let r = RtReadRepr::parse(&v);
            let mut out = vec![0u8; r.buffer_len()];
            r.emit(&mut out).unwrap();
            assert_eq!(&out[..], &data[..l.read_len()]);
            let id = ((data[4] & 0x0F) as u8).min(15);
            let mut st = BoardState::new(id, l);
            st.decode(l, data).unwrap();
            for a in &st.axes[..l.motors as usize] {
                assert!(a.velocity.is_finite());
            }
        }
    }
    for f in [RtFormat::Rev7, RtFormat::Rev8] {
        let mut n = 0;
        for b in RtWriteBlocks::new(f, data) {
            n += 1;
            if b.is_err() || n > 1000 {
                break;
            }
        }
        if let Ok(h) = HubBuffer::new_checked(f, data) {
            let _ = h.timing();
            for e in h.entries().take(1000) {
                if let Ok(e) = e {
                    let _ = e.board_id();
                } else {
                    break;
                }
            }
        }
    }
});
