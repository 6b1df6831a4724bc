//! Proof that one full real-time cycle for 4 QLA boards allocates nothing: the pure codec
//! (emit 4 block-read requests, decode 4 responses into per-axis state, encode the broadcast
//! write) and the whole `RtController` cycle over the in-memory transport after warm-up.
#![allow(unsafe_code)]

mod common;

use common::cycle::CodecCycle;
use common::FakeBoards;
use dvrk_driver::board::port::Port;
use dvrk_driver::board::{
    self,
    rt::{RtController, RtProtocol},
    DiscoverOptions,
};
use dvrk_driver::transport::mem::MemTransport;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // per thread: only the thread under test counts (the test harness's own threads allocate
    // while it runs, which a process-wide flag counted as the cycle's)
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    // `try_with`: no panic while a thread's locals are being torn down
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

// SAFETY: defers every operation to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCS.load(Ordering::SeqCst))
}

#[test]
fn codec_cycle_for_4_qla_boards_allocates_nothing() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut cycle = CodecCycle::qla4();
    let (n, allocs) = count(|| cycle.run());
    assert_eq!(allocs, 0, "allocations in the codec cycle");
    assert_eq!(n, 96);
    assert_eq!(cycle.states[3].axes[0].encoder, 3000);
    assert_eq!(cycle.states[2].axes[3].encoder, 2003);
}

#[test]
fn controller_cycle_over_mem_transport_allocates_nothing_after_warmup() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for proto in [
        RtProtocol::SequentialReadWrite,
        RtProtocol::SequentialReadBroadcastWrite,
        RtProtocol::BroadcastQueryReadWrite,
    ] {
        let mut port = Port::new(MemTransport::new(FakeBoards::qla(&[0, 1, 2, 3], 9)));
        let d = board::discover(&mut port, &DiscoverOptions::default()).unwrap();
        let mut ctl = RtController::new(&d, proto).unwrap();
        for _ in 0..3 {
            ctl.cycle(&mut port).unwrap(); // warm-up: reply buffers are recycled afterwards
        }
        let (r, allocs) = count(|| {
            for k in 0..10u16 {
                for c in ctl.commands_mut() {
                    c.set_dac(0, 0x8000 + k);
                }
                ctl.cycle(&mut port)?;
            }
            Ok::<(), board::Error>(())
        });
        r.unwrap();
        assert_eq!(allocs, 0, "{proto:?}: allocations in 10 cycles");
        assert_eq!(ctl.stats().cycles, 13);
    }
}
