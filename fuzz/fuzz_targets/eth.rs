//! Ethernet framing: control word, extra bytes, raw frame view: never panic; roundtrip.
#![no_main]
use dvrk_driver::wire::eth::{split_request, split_response, Extra, Frame, FrameRepr};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok((cw, rest)) = split_request(data) {
        let mut b = [0u8; 2];
        cw.emit(&mut b).unwrap();
        assert_eq!(&b, &data[..2]);
        assert_eq!(rest.len(), data.len() - 2);
    }
    if let Ok((pkt, x)) = split_response(data) {
        let mut b = [0u8; 8];
        x.emit(&mut b).unwrap();
        assert_eq!(&b[..], &data[pkt.len()..]);
        assert_eq!(Extra::parse(&b).unwrap(), x);
    }
    if let Ok(f) = Frame::new_checked(data) {
        let r = FrameRepr::parse(&f);
        assert_eq!(f.payload().len(), r.length as usize);
        let mut out = vec![0u8; r.buffer_len()];
        r.emit(&mut out).unwrap();
        assert_eq!(&out[..14], &data[..14]);
    }
});
