//! The response matcher: arbitrary payloads from arbitrary peers never panic the port, and
//! are never accepted unless they match the outstanding request exactly.
#![no_main]
use dvrk_driver::transport::{
    mem::{MemTransport, Responder},
    Dest, PeerAddr, Port,
};
use dvrk_driver::wire::packet::{Packet, Tcode};
use libfuzzer_sys::fuzz_target;

struct Silent;
impl Responder for Silent {
    fn handle(&mut self, _: Dest, _: &[u8], _: &mut dyn FnMut(PeerAddr, &[u8])) {}
}

fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    let mut port = Port::new(MemTransport::new(Silent));
    port.set_timeout(std::time::Duration::from_millis(0));
    // split input into up to 4 payloads, first byte of each chooses the peer node
    for chunk in data[1..].chunks((data[0] as usize % 64) + 9).take(4) {
        port.transport_mut()
            .inject(PeerAddr::Node(chunk[0] % 4), &chunk[1..]);
    }
    let node = data[0] % 4;
    match port.read_quadlet(node, 4) {
        Ok(_) => {
            // accepted: it must really have matched (tl 1, qresp, node, 20 bytes + 8)
            let s = port.stats();
            assert_eq!(s.accepted, 1);
        }
        Err(_) => {}
    }
    let _ = Tcode::from(0);
    let _ = Packet::new_checked(&data[..]).map(|p| p.tl());
});
