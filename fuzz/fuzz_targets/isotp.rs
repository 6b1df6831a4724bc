//! ISO-TP reassembly over the in-memory CAN bus: arbitrary frame sequences never panic and
//! never yield a message longer than the buffer.
#![no_main]
use dvrk_driver::transport::can::{IsoTp, MemCanBus, MemFrame};
use embedded_can::{nb::Can, Frame, Id, StandardId};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let bus = MemCanBus::new();
    let mut tx = bus.node();
    let mut rx = IsoTp::new(bus.node());
    let mut rest = data;
    let mut frames = 0;
    while rest.len() >= 2 && frames < 200 {
        let len = (rest[0] as usize) % 65;
        let id = 0x700 + (rest[1] as u16 % 4);
        rest = &rest[2..];
        let n = len.min(rest.len());
        let flen = dvrk_driver::transport::can::fd_len(n);
        let mut buf = [0u8; 64];
        buf[..n].copy_from_slice(&rest[..n]);
        rest = &rest[n..];
        if let Some(f) = MemFrame::new(Id::Standard(StandardId::new(id).unwrap()), &buf[..flen]) {
            let _ = tx.transmit(&f);
            frames += 1;
        }
    }
    let mut out = [0u8; 300];
    while let Ok((n, _)) = rx.recv(&mut out, std::time::Duration::ZERO, |_| Some(None)) {
        assert!(n <= out.len());
    }
});
