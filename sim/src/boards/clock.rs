//! Clocks that tell a served rig what time it is.
//!
//! - [`ClockMode::Wall`]: simulated time = wall time since the server started (real-time HIL: the
//!   watchdog trips when the host really stops writing).
//! - [`ClockMode::Lockstep`]: a virtual clock that advances by one control period per host cycle
//!   of real-time writes ([`LockstepClock`]): deterministic and as fast as the host can go. Time
//!   does not pass while the host is idle, so the watchdog never trips on its own in this mode.

use super::board::SimTime;
use mts_hal::{Clock, SystemClock};
use std::time::Duration;

/// Which clock a server uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// Wall clock.
    Wall,
    /// Virtual clock advancing `period` per real-time write cycle.
    Lockstep {
        /// Control period, e.g. 1/1500 s.
        period: Duration,
    },
}

/// Virtual clock for lockstep simulation.
///
/// A "cycle" is complete when every board of the rig has received a real-time block write
/// (sequential writes, or one broadcast write) since the last advance; the clock then advances by
/// one period. If a board is written twice before the others (a host that writes only some
/// boards), the second write starts a new cycle: the clock advances first. Reads and other
/// traffic happen at the current virtual time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LockstepClock {
    period: Duration,
    now: SimTime,
    written: u16,
    cycles: u64,
}

impl LockstepClock {
    /// A clock at time 0 with the given period.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            now: Duration::ZERO,
            written: 0,
            cycles: 0,
        }
    }
    /// Current virtual time.
    pub fn now(&self) -> SimTime {
        self.now
    }
    /// Completed cycles.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }
    /// Account for the real-time writes of one request: `rt_writes` = mask of boards written
    /// (bit = board id), `all` = mask of all boards of the rig.
    pub fn observe(&mut self, rt_writes: u16, all: u16) {
        if rt_writes == 0 {
            return;
        }
        if self.written & rt_writes != 0 {
            self.tick();
        }
        self.written |= rt_writes;
        if self.written & all == all {
            self.tick();
        }
    }
    /// Let `d` pass with no host traffic (a host that stalls): the next cycle starts at
    /// `now + d`, and the boards' watchdogs see the silence when the rig is advanced there.
    pub fn skip(&mut self, d: Duration) {
        self.now += d;
        self.written = 0;
    }
    fn tick(&mut self) {
        self.now += self.period;
        self.written = 0;
        self.cycles += 1;
    }
}

/// The time source of a running server: the workspace's monotonic [`SystemClock`]
/// (`mts_hal`), or the lockstep clock.
#[derive(Debug, Clone, Copy)]
pub enum RigClock {
    /// Wall time since the server started (monotonic).
    Wall(SystemClock),
    /// Virtual lockstep clock.
    Lockstep(LockstepClock),
}

impl RigClock {
    /// A clock of the given mode starting now (wall) or at 0 (lockstep).
    pub fn new(mode: ClockMode) -> Self {
        match mode {
            ClockMode::Wall => RigClock::Wall(SystemClock::new()),
            ClockMode::Lockstep { period } => RigClock::Lockstep(LockstepClock::new(period)),
        }
    }
    /// Current simulated time.
    pub fn now(&self) -> SimTime {
        match self {
            RigClock::Wall(c) => c.now(),
            RigClock::Lockstep(c) => c.now(),
        }
    }
    /// See [`LockstepClock::observe`]; a no-op for the wall clock.
    pub fn observe(&mut self, rt_writes: u16, all: u16) {
        if let RigClock::Lockstep(c) = self {
            c.observe(rt_writes, all);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lockstep_advances_once_per_full_cycle() {
        let p = Duration::from_micros(500);
        let mut c = LockstepClock::new(p);
        c.observe(0, 0b11);
        assert_eq!(c.now(), Duration::ZERO);
        c.observe(0b01, 0b11);
        assert_eq!(c.now(), Duration::ZERO);
        c.observe(0b10, 0b11);
        assert_eq!(c.now(), p);
        c.observe(0b11, 0b11);
        assert_eq!(c.now(), 2 * p);
        // host writes only board 0, repeatedly: each write starts a new cycle
        c.observe(0b01, 0b11);
        c.observe(0b01, 0b11);
        assert_eq!(c.now(), 3 * p);
        assert_eq!(c.cycles(), 3);
        // a host stall: time passes, the half-written cycle is forgotten
        c.skip(Duration::from_millis(200));
        assert_eq!(c.now(), 3 * p + Duration::from_millis(200));
        c.observe(0b10, 0b11);
        assert_eq!(c.now(), 3 * p + Duration::from_millis(200));
    }
}
