//! Time as a value passed in: the [`Clock`] trait, the one clock abstraction of the workspace.
//!
//! Logic in this workspace never reads the wall clock itself. A task receives a `Clock` and asks
//! it for `now()` (a monotonic [`Duration`] since the clock's own epoch) and to `sleep_until` a
//! deadline. On the robot that is [`SystemClock`]; in lockstep simulation it is a virtual clock
//! that jumps to the deadline, so a run is deterministic and faster than real time; in unit tests
//! it is [`crate::mock::ManualClock`].
//!
//! One meaning per name: [`SystemClock`] is the operating system's *monotonic* clock (epoch =
//! when the value was made); [`UtcClock`] is calendar time since the UNIX epoch, which can
//! jump, for timestamps written to files (pcap captures) and never for control.

use std::time::{Duration, Instant};

/// A monotonic clock.
pub trait Clock: Send + Sync {
    /// Time since this clock's epoch (monotonic, never goes backwards).
    fn now(&self) -> Duration;

    /// Blocks (or, for a virtual clock, advances time) until `now() >= deadline`.
    /// Returns at once if the deadline has passed.
    fn sleep_until(&self, deadline: Duration);

    /// Sleeps for `dt` from now.
    fn sleep(&self, dt: Duration) {
        let deadline = self.now() + dt;
        self.sleep_until(deadline);
    }
}

impl<C: Clock + ?Sized> Clock for &C {
    fn now(&self) -> Duration {
        (**self).now()
    }
    fn sleep_until(&self, deadline: Duration) {
        (**self).sleep_until(deadline)
    }
}

impl<C: Clock + ?Sized> Clock for std::sync::Arc<C> {
    fn now(&self) -> Duration {
        (**self).now()
    }
    fn sleep_until(&self, deadline: Duration) {
        (**self).sleep_until(deadline)
    }
}

/// The operating system's monotonic clock; epoch = when the value was created.
#[derive(Debug, Clone, Copy)]
pub struct SystemClock {
    epoch: Instant,
}

impl SystemClock {
    /// A clock whose epoch is now.
    pub fn new() -> Self {
        Self {
            epoch: Instant::now(),
        }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }
    fn sleep_until(&self, deadline: Duration) {
        let now = self.now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
    }
}

/// Calendar (UTC) time since the UNIX epoch, for timestamps in files (e.g. pcap captures) that
/// other tools read. It can jump (NTP, the administrator): never use it for deadlines or
/// control; `now()` of a clock set before 1970 is 0.
#[derive(Debug, Clone, Copy, Default)]
pub struct UtcClock;

impl Clock for UtcClock {
    fn now(&self) -> Duration {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default()
    }
    fn sleep_until(&self, deadline: Duration) {
        let now = self.now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn system_clock_is_monotonic_and_sleeps() {
        let c = SystemClock::new();
        let a = c.now();
        c.sleep(Duration::from_millis(2));
        let b = c.now();
        assert!(b >= a + Duration::from_millis(2), "{a:?} then {b:?}");
    }

    #[test]
    fn utc_clock_is_calendar_time() {
        // after 2020-01-01 and before 2200: seconds since 1970, not since the value was made
        let t = UtcClock.now().as_secs();
        assert!((1_577_836_800..7_258_118_400).contains(&t), "{t}");
    }
}
