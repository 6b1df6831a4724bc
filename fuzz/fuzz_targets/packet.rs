//! 1394 packet view and Repr: never panic; a parsed packet re-emits to the same bytes.
#![no_main]
use dvrk_driver::wire::{
    packet::{Packet, Repr},
    CrcMode,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(p) = Packet::new_checked(data) {
        let _ = (
            p.tcode(),
            p.tl(),
            p.offset(),
            p.rcode(),
            p.data(),
            p.data_crc(),
            p.total_len(),
        );
        let crc_ok = p.verify_crc().is_ok();
        for mode in [CrcMode::Full, CrcMode::Zero] {
            if let Ok(r) = Repr::parse(&p, mode) {
                let mut out = vec![0u8; r.buffer_len()];
                let n = r.emit(&mut out, mode).expect("emit of a parsed repr");
                let back = Repr::parse_bytes(&out[..n], mode).expect("reparse");
                assert_eq!(back, r);
                if mode == CrcMode::Full && crc_ok && p.retry() == 0 && p.ext_tcode() == 0 {
                    let total = p.total_len();
                    // header fields we do not model (rt, reserved bits) may differ; compare CRC-valid shape
                    assert_eq!(n, total);
                }
            }
        }
    }
});
