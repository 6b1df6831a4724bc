//! What the integration tests share.

use mts_crtk::client::CrtkArm;
use mts_hal::{Arm, OperatingState, UtcClock};
use std::time::{Duration, Instant};

/// Waits until `arm` reports ready (enabled, homed, not busy), polling every 5 ms; panics
/// naming `what` if it faults (with the errors it reported) or is not ready within `timeout`.
pub(crate) fn wait_ready(arm: &mut CrtkArm<UtcClock>, what: &str, timeout: Duration) {
    let t0 = Instant::now();
    loop {
        let s = arm.operating_state().unwrap();
        if s.is_ready() {
            return;
        }
        assert!(
            s.state != OperatingState::Fault,
            "{what}: {s:?} {:?}",
            arm.take_errors()
        );
        assert!(t0.elapsed() < timeout, "{what}: {s:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}
