//! Encode + decode of one full real-time cycle for 4 QLA boards (target ≤ 1 µs), and the same
//! cycle through `RtController` over the in-memory transport with a fake board set.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use dvrk_driver::board::port::Port;
use dvrk_driver::board::{
    self,
    rt::{RtController, RtProtocol},
    DiscoverOptions,
};
use dvrk_driver::transport::mem::MemTransport;
use std::hint::black_box;

fn codec(c: &mut Criterion) {
    let mut cycle = common::cycle::CodecCycle::qla4();
    c.bench_function("rt_cycle_codec_4qla", |bch| {
        bch.iter(|| {
            black_box(cycle.run());
            black_box(&cycle.tx);
            black_box(&cycle.states);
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
