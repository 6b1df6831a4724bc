//! One simulated FPGA1394 board (firmware Rev 9) with a QLA (4 axes) or DQLA (8 axes): the
//! register file and the firmware's behaviour, as a deterministic state machine driven by a
//! simulated time passed in ([`SimTime`], a `Duration` since the rig started).
//!
//! The board does not own physics: `Rig` gathers [`Board::axis_command`] from every
//! board, steps the [`Plant`](super::plant::Plant)s and feeds the readings back through
//! [`Board::set_sense`]. Addresses are the 16-bit offsets of `dvrk-protocol.md` §2
//! (`space<<12 | channel<<4 | reg`).

use super::dallas::{DallasPort, Instrument};
use super::plant::{ActuatorCommand, ActuatorSense};
use super::prom::{FpgaProm, QlaProm, SerialNumber};
use dvrk_driver::wire::rt::{RtLayout, RtReadRepr, MAX_MOTORS};
use std::time::Duration;

/// Simulated time: elapsed time since the rig started.
pub type SimTime = Duration;

/// FPGA system clock, Hz (49.152 MHz).
pub const SYSCLK_HZ: u64 = 49_152_000;
/// Nominal DAC/ADC scale, bits per ampere (16 bit over ±6.25 A).
pub const BITS_PER_AMP: f64 = 65536.0 / 12.5;
/// Pot ADC full scale, volts.
pub const POT_FULL_SCALE_V: f64 = 4.5;
/// Time the amplifiers are held off after motor-voltage-good rises.
pub const MV_GOOD_HOLDOFF: Duration = Duration::from_millis(40);
/// FPGA current-safety trip: persistence of the violation.
pub const SAFETY_TRIP_TIME: Duration = Duration::from_millis(50);
/// FPGA current-safety margin, bits (≈ 440 mA).
pub const SAFETY_MARGIN_BITS: u32 = 0x900;
/// Watchdog count unit in sysclk ticks (5.2083 µs).
pub const WATCHDOG_TICKS_PER_COUNT: u64 = 256;
/// Power-up watchdog period (30 ms).
pub const WATCHDOG_DEFAULT: u32 = 0x1680;
/// Amp-enable delay unit (20.83 µs = 1024 ticks).
pub const ENABLE_DELAY_TICKS_PER_COUNT: u64 = 1024;
/// Default amp-enable delay (120 units = 2.5 ms).
pub const ENABLE_DELAY_DEFAULT: u8 = 120;
/// Default current limit for voltage mode (≈ 200 mA).
pub const CURRENT_LIMIT_DEFAULT: u16 = 0x0418;
/// Firmware revision reported in register 7.
pub const FIRMWARE_REV: u32 = 9;
/// Git description reported in register 15 (Rev9 tag 853301d, clean).
pub const GIT_DESCRIPTION: u32 = 0x8533_01d0;
/// IP address "unassigned" value of register 11.
pub const IP_UNASSIGNED: u32 = 0xFFFF_FFFF;

/// Convert a simulated time to sysclk ticks.
pub fn ticks(t: SimTime) -> u64 {
    (t.as_nanos() * SYSCLK_HZ as u128 / 1_000_000_000) as u64
}

/// Convert sysclk ticks to a duration.
pub fn ticks_to_duration(ticks: u64) -> Duration {
    Duration::from_nanos((ticks as u128 * 1_000_000_000 / SYSCLK_HZ as u128) as u64)
}

/// The board's hardware (register 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BoardKind {
    /// FPGA + one QLA: 4 axes, hardware version "QLA1".
    Qla,
    /// FPGA + DQLA: 8 axes, hardware version "DQLA".
    Dqla,
}

impl BoardKind {
    /// Number of motor/encoder channels.
    pub fn axes(self) -> usize {
        match self {
            BoardKind::Qla => 4,
            BoardKind::Dqla => 8,
        }
    }
    /// Value of the hardware-version register (ASCII).
    pub fn hardware_version(self) -> u32 {
        match self {
            BoardKind::Qla => 0x514C_4131,
            BoardKind::Dqla => 0x4451_4C41,
        }
    }
}

/// FPGA board generation, as reported by register 12.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FpgaGen {
    /// FPGA V2 (100 Mb Ethernet, bridge topology only).
    V2,
    /// FPGA V3 (two-port gigabit switch, Ethernet-only capable).
    V3,
}

/// Static configuration of a simulated board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardConfig {
    /// Board id (rotary switch), 0..=15.
    pub id: u8,
    /// QLA or DQLA.
    pub kind: BoardKind,
    /// FPGA generation (V3 unless simulating a bridge rig of V2 boards).
    pub fpga: FpgaGen,
    /// Delay from power enable (with the relay closed) until motor-voltage-good rises.
    pub mv_good_delay: Duration,
    /// Ambient temperature, °C.
    pub ambient_c: f64,
    /// Serial number of the FPGA board (its PROM holds `FPGA <serial>`).
    pub fpga_serial: SerialNumber,
    /// Serial numbers of the QLA(s) (each EEPROM holds `QLA <serial>`); a QLA uses the first,
    /// a DQLA both.
    pub qla_serials: [SerialNumber; 2],
}

impl From<dvrk_driver::arm::config::BoardType> for BoardKind {
    fn from(t: dvrk_driver::arm::config::BoardType) -> Self {
        match t {
            dvrk_driver::arm::config::BoardType::Qla => BoardKind::Qla,
            dvrk_driver::arm::config::BoardType::Dqla => BoardKind::Dqla,
        }
    }
}

impl BoardConfig {
    /// The boards an arm's IO configuration names, in its order, each a default V3 board
    /// ([`BoardConfig::new`]) of the configured id and kind.
    pub fn for_arm(arm: &dvrk_driver::arm::ArmConfig) -> impl Iterator<Item = BoardConfig> + '_ {
        arm.boards
            .iter()
            .map(|b| BoardConfig::new(b.id, b.kind.into()))
    }

    /// A V3 board of the given kind and id with default timing and serial numbers (FPGA
    /// `9000-<id>`, QLA `8000-<id>1`, second QLA of a DQLA `8000-<id>2`).
    pub fn new(id: u8, kind: BoardKind) -> Self {
        let (fpga_serial, qla_serials) = SerialNumber::defaults(id);
        Self {
            id,
            kind,
            fpga: FpgaGen::V3,
            mv_good_delay: Duration::from_millis(5),
            ambient_c: 30.0,
            fpga_serial,
            qla_serials,
        }
    }
}

/// Fault injection on one axis of a simulated board.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisFault {
    /// Added to the measured current the ADC reports, A (drives the FPGA safety trip).
    pub current_offset_a: f64,
}

/// Per-axis state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    dac: u16,
    ctrl_mode: u8,
    enable_requested: bool,
    enable_time: SimTime,
    amp_on: bool,
    safety_trip: bool,
    violation_since: Option<SimTime>,
    preload: u32,
    plant_at_preload: i64,
    enc_overflow: bool,
    sense: ActuatorSense,
    last_count: i64,
    last_edge: SimTime,
    edge_count: u32,
    dir_changed: bool,
    last_dir_pos: bool,
    disable_safety: bool,
    force_disable_follower: bool,
    enable_delay: u8,
    current_limit: u16,
    dout_ctrl: u32,
    fault: AxisFault,
}

impl Axis {
    fn new() -> Self {
        Self {
            dac: 0x8000,
            ctrl_mode: 0,
            enable_requested: false,
            enable_time: Duration::ZERO,
            amp_on: false,
            safety_trip: false,
            violation_since: None,
            preload: 0x80_0000,
            plant_at_preload: 0,
            enc_overflow: false,
            sense: ActuatorSense::default(),
            last_count: 0,
            last_edge: Duration::ZERO,
            edge_count: 0,
            dir_changed: false,
            last_dir_pos: true,
            disable_safety: false,
            force_disable_follower: false,
            enable_delay: ENABLE_DELAY_DEFAULT,
            current_limit: CURRENT_LIMIT_DEFAULT,
            dout_ctrl: 0,
            fault: AxisFault::default(),
        }
    }

    fn adc_current_bits(&self) -> u16 {
        amps_to_bits(self.sense.current_a + self.fault.current_offset_a)
    }

    fn encoder_raw(&self) -> i64 {
        self.preload as i64 + (self.sense.encoder_counts - self.plant_at_preload)
    }
}

/// Convert a current to DAC/ADC bits (0x8000 = 0 A), saturating.
pub fn amps_to_bits(a: f64) -> u16 {
    let b = (a * BITS_PER_AMP + 32768.0).round();
    if b.is_nan() {
        0x8000
    } else {
        b.clamp(0.0, 65535.0) as u16
    }
}

/// Convert DAC/ADC bits to a current (0x8000 = 0 A).
pub fn bits_to_amps(b: u16) -> f64 {
    (b as f64 - 32768.0) / BITS_PER_AMP
}

/// One simulated board. Create with [`Board::new`]; normally driven by a `Rig`.
#[derive(Debug, Clone)]
pub struct Board {
    cfg: BoardConfig,
    axes: Vec<Axis>,
    power_enable: bool,
    relay: bool,
    supply_on_since: Option<SimTime>,
    mv_good: bool,
    mv_good_since: SimTime,
    watchdog_period: u32,
    watchdog_led: bool,
    last_write: SimTime,
    watchdog_timeout: bool,
    /// When the watchdog last timed out (simulated time of the step that cut the amplifiers).
    watchdog_tripped_at: Option<SimTime>,
    last_rt_read: SimTime,
    dout: u8,
    ip: u32,
    eth_errors: u32,
    udp_mode: bool,
    phy_data: u32,
    node_id: u8,
    temperature_c: [f64; 4],
    now: SimTime,
    packet_errors: u8,
    fpga_prom: FpgaProm,
    qla_proms: Vec<QlaProm>,
    dallas: DallasPort,
    eth_links: (bool, bool),
}

/// Result of applying a status (or control-quadlet) write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StatusEffect {
    /// Applied.
    Applied,
    /// The board was asked to reboot (bits 20/21).
    Reboot,
}

impl Board {
    /// A board at power-up, at simulated time 0.
    pub fn new(cfg: BoardConfig) -> Self {
        let n = cfg.kind.axes();
        Self {
            cfg,
            axes: vec![Axis::new(); n],
            power_enable: false,
            relay: false,
            supply_on_since: None,
            mv_good: false,
            mv_good_since: Duration::ZERO,
            watchdog_period: WATCHDOG_DEFAULT,
            watchdog_led: false,
            last_write: Duration::ZERO,
            watchdog_timeout: false,
            watchdog_tripped_at: None,
            last_rt_read: Duration::ZERO,
            dout: 0,
            ip: IP_UNASSIGNED,
            eth_errors: 0,
            udp_mode: false,
            phy_data: 0,
            node_id: cfg.id,
            temperature_c: [cfg.ambient_c; 4],
            now: Duration::ZERO,
            packet_errors: 0,
            fpga_prom: FpgaProm::new(cfg.fpga_serial, cfg.fpga == FpgaGen::V3),
            qla_proms: match cfg.kind {
                BoardKind::Qla => vec![QlaProm::new(cfg.qla_serials[0])],
                BoardKind::Dqla => cfg.qla_serials.iter().map(|&s| QlaProm::new(s)).collect(),
            },
            dallas: DallasPort::new(),
            eth_links: (true, false),
        }
    }

    /// Static configuration.
    pub fn config(&self) -> &BoardConfig {
        &self.cfg
    }
    /// Board id (rotary switch).
    pub fn id(&self) -> u8 {
        self.cfg.id
    }
    /// Number of axes.
    pub fn axes(&self) -> usize {
        self.axes.len()
    }
    /// FireWire / Ethernet node id used in packet headers.
    pub fn node_id(&self) -> u8 {
        self.node_id
    }
    pub(crate) fn set_node_id(&mut self, n: u8) {
        self.node_id = n & 0x3F;
    }
    pub(crate) fn set_udp_mode(&mut self, on: bool) {
        self.udp_mode = on;
    }
    /// Which of the two Ethernet ports (V3) have a link: port 1 toward the host, port 2 toward
    /// the next board of the chain.
    pub(crate) fn set_eth_links(&mut self, toward_host: bool, onward: bool) {
        self.eth_links = (toward_host, onward);
    }
    pub(crate) fn note_dest_error(&mut self) {
        self.eth_errors |= 1 << 25;
        self.packet_errors = self.packet_errors.wrapping_add(1);
    }
    pub(crate) fn note_packet_error(&mut self) {
        self.packet_errors = self.packet_errors.wrapping_add(1);
    }
    /// Count of malformed requests seen (byte 3 of the Ethernet extra bytes).
    pub fn packet_errors(&self) -> u8 {
        self.packet_errors
    }
    /// Time of the board's state (last `advance`).
    pub fn now(&self) -> SimTime {
        self.now
    }
    /// Whether the watchdog has timed out (status bit 23).
    pub fn watchdog_timed_out(&self) -> bool {
        self.watchdog_timeout
    }

    /// When the watchdog last timed out and cut the amplifiers (simulated time), if it did.
    pub fn watchdog_tripped_at(&self) -> Option<SimTime> {
        self.watchdog_tripped_at
    }

    /// When a write addressed to this board last arrived (what the watchdog counts from).
    pub fn last_write(&self) -> SimTime {
        self.last_write
    }

    /// The watchdog period (0 = off).
    pub fn watchdog_period(&self) -> Duration {
        ticks_to_duration(self.watchdog_period as u64 * WATCHDOG_TICKS_PER_COUNT)
    }
    /// Whether board power is enabled (status bit 18).
    pub fn power_enabled(&self) -> bool {
        self.power_enable
    }
    /// Whether motor voltage is good (status bit 19).
    pub fn motor_voltage_good(&self) -> bool {
        self.mv_good
    }
    /// Whether amplifier `axis` (0-based) is on. Out-of-range axes are off.
    pub fn amp_on(&self, axis: usize) -> bool {
        self.axes.get(axis).is_some_and(|a| a.amp_on)
    }
    /// Whether the FPGA current safety check has tripped on `axis`.
    pub fn safety_tripped(&self, axis: usize) -> bool {
        self.axes.get(axis).is_some_and(|a| a.safety_trip)
    }
    /// Last DAC setpoint of `axis` (bits, 0x8000 = 0 A).
    pub fn dac(&self, axis: usize) -> Option<u16> {
        self.axes.get(axis).map(|a| a.dac)
    }
    /// Inject (or clear, with the default) a fault on `axis`. Out-of-range axes are ignored.
    pub fn set_fault(&mut self, axis: usize, fault: AxisFault) {
        if let Some(a) = self.axes.get_mut(axis) {
            a.fault = fault;
        }
    }
    /// IP address register value (board's own address, first octet in bits 7:0).
    pub fn ip_register(&self) -> u32 {
        self.ip
    }
    /// Insert (`Some`) or remove (`None`) the instrument whose DS2505 chip is on this board's
    /// 1-wire line (on a PSM: the second QLA, e.g. board 7 for PSM1).
    pub fn set_instrument(&mut self, instrument: Option<Instrument>) {
        self.dallas.set_instrument(instrument);
    }
    /// The instrument on this board's 1-wire line.
    pub fn instrument(&self) -> Option<Instrument> {
        self.dallas.instrument()
    }
    /// The text the QLA EEPROM `prom` (0; DQLA 0 and 1) holds at address 0.
    pub fn qla_serial_text(&self, prom: usize) -> Option<String> {
        self.qla_proms.get(prom).map(|p| p.serial_text())
    }

    /// What the amplifier of `axis` delivers right now (for the plant).
    pub fn axis_command(&self, axis: usize) -> ActuatorCommand {
        match self.axes.get(axis) {
            Some(a) => ActuatorCommand {
                current_a: bits_to_amps(a.dac),
                amp_on: a.amp_on,
            },
            None => ActuatorCommand::default(),
        }
    }

    /// Feed the plant's readings for `axis` at time `now` (after the plant stepped by `dt`).
    pub fn set_sense(&mut self, axis: usize, sense: ActuatorSense, now: SimTime, dt: Duration) {
        let Some(a) = self.axes.get_mut(axis) else {
            return;
        };
        if sense.encoder_counts != a.last_count {
            let pos = sense.encoder_counts > a.last_count;
            if pos != a.last_dir_pos {
                a.dir_changed = true;
            }
            a.last_dir_pos = pos;
            a.edge_count = a
                .edge_count
                .wrapping_add((sense.encoder_counts - a.last_count).unsigned_abs() as u32);
            a.last_count = sense.encoder_counts;
            a.last_edge = now;
        }
        a.sense = sense;
        let raw = a.encoder_raw();
        if !(0..(1 << 24)).contains(&raw) {
            a.enc_overflow = true;
        }
        // FPGA current safety check (current mode).
        let meas = a.adc_current_bits() as i32 - 0x8000;
        let cmd = a.dac as i32 - 0x8000;
        let quiet = (0x7D00..=0x8300).contains(&(a.adc_current_bits() as i32));
        let near_full = cmd.unsigned_abs() + SAFETY_MARGIN_BITS >= 0x8000;
        let violating = !a.disable_safety
            && a.ctrl_mode == 0
            && !quiet
            && !near_full
            && meas.unsigned_abs() > cmd.unsigned_abs() + SAFETY_MARGIN_BITS;
        if violating {
            let since = *a.violation_since.get_or_insert(now.saturating_sub(dt));
            if now.saturating_sub(since) >= SAFETY_TRIP_TIME && !a.safety_trip {
                a.safety_trip = true;
                a.enable_requested = false;
                a.amp_on = false;
            }
        } else {
            a.violation_since = None;
        }
        // Temperature: each sensor sees two axes; first-order with 60 s time constant.
        let sensor = axis / 2;
        if let Some(t) = self.temperature_c.get_mut(sensor) {
            let i = sense.current_a;
            let target_rise = 4.0 * i * i;
            let k = (dt.as_secs_f64() / 60.0).min(1.0);
            *t += k * (self.cfg.ambient_c + target_rise - *t) / 2.0;
        }
    }

    /// Set the initial plant reading of `axis`: the encoder counter reads the preload value
    /// (0x800000 at power-up) at this position.
    pub(crate) fn init_sense(&mut self, axis: usize, sense: ActuatorSense) {
        if let Some(a) = self.axes.get_mut(axis) {
            a.sense = sense;
            a.last_count = sense.encoder_counts;
            a.plant_at_preload = sense.encoder_counts;
            a.enc_overflow = false;
        }
    }

    /// Reboot (status write 0x00300000): back to power-up state, keeping what the sensors see.
    pub(crate) fn reboot(&mut self, now: SimTime) {
        let cfg = self.cfg;
        let node = self.node_id;
        let udp = self.udp_mode;
        let links = self.eth_links;
        let senses: Vec<ActuatorSense> = self.axes.iter().map(|a| a.sense).collect();
        let faults: Vec<AxisFault> = self.axes.iter().map(|a| a.fault).collect();
        let instrument = self.dallas.instrument();
        let proms = std::mem::take(&mut self.qla_proms);
        *self = Board::new(cfg);
        self.dallas.set_instrument(instrument);
        self.qla_proms = proms;
        self.node_id = node;
        self.udp_mode = udp;
        self.eth_links = links;
        self.now = now;
        self.last_write = now;
        self.last_rt_read = now;
        for (i, s) in senses.into_iter().enumerate() {
            self.init_sense(i, s);
            self.axes[i].fault = faults[i];
            self.axes[i].last_edge = now;
        }
    }

    /// Advance the board's own timers (watchdog, supply, interlocks) to `now`.
    pub fn advance(&mut self, now: SimTime) {
        if now < self.now {
            return;
        }
        self.now = now;
        // Watchdog.
        if self.watchdog_period != 0 && !self.watchdog_timeout {
            let period = ticks_to_duration(self.watchdog_period as u64 * WATCHDOG_TICKS_PER_COUNT);
            if now.saturating_sub(self.last_write) >= period {
                self.watchdog_timeout = true;
                self.watchdog_tripped_at = Some(now);
                for a in &mut self.axes {
                    a.enable_requested = false;
                    a.amp_on = false;
                }
            }
        }
        // Motor supply.
        let supply = self.power_enable && self.relay;
        if supply {
            let since = *self.supply_on_since.get_or_insert(now);
            if !self.mv_good && now.saturating_sub(since) >= self.cfg.mv_good_delay {
                self.mv_good = true;
                self.mv_good_since = since + self.cfg.mv_good_delay;
            }
        } else {
            self.supply_on_since = None;
            self.mv_good = false;
        }
        // Amplifiers.
        let holdoff_end = self.mv_good_since + MV_GOOD_HOLDOFF;
        for a in &mut self.axes {
            if !self.power_enable {
                a.enable_requested = false;
            }
            let start = a.enable_time.max(holdoff_end);
            let delay = ticks_to_duration(a.enable_delay as u64 * ENABLE_DELAY_TICKS_PER_COUNT);
            a.amp_on = a.enable_requested
                && self.power_enable
                && self.mv_good
                && !a.safety_trip
                && !self.watchdog_timeout
                && now >= start + delay;
        }
    }

    fn refresh_watchdog(&mut self, now: SimTime) {
        self.last_write = now;
    }

    /// Record that a write addressed to this board arrived (refreshes the watchdog).
    pub(crate) fn note_write(&mut self, now: SimTime) {
        self.refresh_watchdog(now);
    }

    fn request_amp(&mut self, axis: usize, on: bool, now: SimTime) {
        let power = self.power_enable;
        if let Some(a) = self.axes.get_mut(axis) {
            if on {
                if power {
                    if !a.enable_requested {
                        a.enable_time = now;
                    }
                    a.enable_requested = true;
                    a.safety_trip = false;
                    a.violation_since = None;
                }
            } else {
                a.enable_requested = false;
                a.amp_on = false;
            }
        }
    }

    /// Apply a masked status write (register 0, or the control quadlet of a real-time write with
    /// `rt = true`, where only bits 19:0 act).
    pub(crate) fn write_status(&mut self, v: u32, now: SimTime, rt: bool) -> StatusEffect {
        let v = if rt { v & 0x000F_FFFF } else { v };
        if v & (1 << 21) != 0 && v & (1 << 20) != 0 {
            return StatusEffect::Reboot;
        }
        let mut clear_flags = false;
        if v & (1 << 17) != 0 {
            self.relay = v & (1 << 16) != 0;
        }
        if v & (1 << 19) != 0 {
            let on = v & (1 << 18) != 0;
            self.power_enable = on;
            if on {
                clear_flags = true;
            } else {
                for a in &mut self.axes {
                    a.enable_requested = false;
                    a.amp_on = false;
                }
            }
        }
        let (mask, vals) = match self.cfg.kind {
            BoardKind::Qla => ((v >> 8) & 0xF, v & 0xF),
            BoardKind::Dqla => ((v >> 8) & 0xFF, v & 0xFF),
        };
        for i in 0..self.axes.len() {
            if mask & (1 << i) != 0 {
                let on = vals & (1 << i) != 0;
                if on {
                    clear_flags = true;
                }
                self.request_amp(i, on, now);
            }
        }
        if clear_flags {
            self.watchdog_timeout = false;
            for a in &mut self.axes {
                a.safety_trip = false;
            }
        }
        self.advance(now);
        StatusEffect::Applied
    }

    /// Current value of the status register.
    pub fn status(&self) -> u32 {
        let n = self.axes.len() as u32;
        let mut s = ((n & 0xF) << 28) | ((self.cfg.id as u32 & 0xF) << 24);
        if self.watchdog_timeout {
            s |= 1 << 23;
        }
        s |= 1 << 22; // quad-DAC type
        s |= 1 << 21; // DOUT config valid
        if self.cfg.kind == BoardKind::Qla {
            s |= 1 << 20; // bidirectional DOUT (QLA 1.4+: what the DS2505 interface needs)
        }
        if self.mv_good {
            s |= 1 << 19;
        }
        if self.power_enable {
            s |= 1 << 18;
        }
        if self.relay {
            s |= (1 << 17) | (1 << 16) | (1 << 14);
        }
        s |= 1 << 12; // I/O expander present
        for (i, a) in self.axes.iter().enumerate() {
            let (on_bit, trip_bit) = if i < 4 {
                (8 + i, 4 + i)
            } else {
                (i - 4, 4 + i - 4)
            };
            if a.amp_on {
                s |= 1 << on_bit;
                if i < 4 && self.cfg.kind == BoardKind::Qla {
                    s |= 1 << i;
                }
            }
            if a.safety_trip {
                s |= 1 << trip_bit;
            }
        }
        if self.cfg.kind == BoardKind::Dqla && self.mv_good {
            s |= (1 << 15) | (1 << 14);
        }
        s
    }

    fn digital_inputs(&self) -> u32 {
        let mut home = 0u32;
        let mut pos = 0u32;
        let mut neg = 0u32;
        let mut enc_a = 0u32;
        let mut enc_b = 0u32;
        for (i, a) in self.axes.iter().enumerate() {
            home |= (a.sense.home as u32) << i;
            pos |= (a.sense.pos_limit as u32) << i;
            neg |= (a.sense.neg_limit as u32) << i;
            let (qa, qb) = quadrature(a.sense.encoder_counts);
            enc_a |= (qa as u32) << i;
            enc_b |= (qb as u32) << i;
        }
        let dout = self.dout as u32;
        match self.cfg.kind {
            BoardKind::Qla => {
                ((self.mv_good as u32) << 28)
                    | ((enc_a & 0xF) << 24)
                    | ((enc_b & 0xF) << 20)
                    | ((dout & 0xF) << 12)
                    | ((neg & 0xF) << 8)
                    | ((pos & 0xF) << 4)
                    | (home & 0xF)
            }
            BoardKind::Dqla => {
                (((dout >> 4) & 0xF) << 28)
                    | (((neg >> 4) & 0xF) << 24)
                    | (((pos >> 4) & 0xF) << 20)
                    | (((home >> 4) & 0xF) << 16)
                    | ((dout & 0xF) << 12)
                    | ((neg & 0xF) << 8)
                    | ((pos & 0xF) << 4)
                    | (home & 0xF)
            }
        }
    }

    fn temperature(&self) -> u32 {
        let t = |c: f64| ((c * 2.0).round().clamp(0.0, 255.0)) as u32;
        let base = (t(self.temperature_c[0]) << 8) | t(self.temperature_c[1]);
        match self.cfg.kind {
            BoardKind::Qla => base,
            BoardKind::Dqla => {
                (t(self.temperature_c[2]) << 24) | (t(self.temperature_c[3]) << 16) | base
            }
        }
    }

    /// Register 12. FPGA V3 (`FPGA1394V3.v`): 31:30 = 01, 28:25 frame / IPv4 / UDP-port /
    /// destination errors, 23 125 MHz clock ok, 22 state error, 21 200 MHz clock ok, 20 UDP
    /// mode, 15:8 and 7:0 the two ports' PHY status (7 init ok, 6 IRQ wired (V3.1), 5 link,
    /// 4:3 speed, 2 = 1000 Mb/s). FPGA V2: bit 31, UDP mode, errors.
    fn eth_status(&self) -> u32 {
        let port = |link: bool| if link { 0xF0 } else { 0xC0 };
        let gen = match self.cfg.fpga {
            FpgaGen::V3 => {
                0x4000_0000
                    | (1 << 23)
                    | (1 << 21)
                    | (port(self.eth_links.1) << 8)
                    | port(self.eth_links.0)
            }
            FpgaGen::V2 => 0x8000_0000,
        };
        gen | ((self.udp_mode as u32) << 20) | self.eth_errors
    }

    fn adc(&self, a: &Axis) -> u32 {
        let pot = (a.sense.pot_v / POT_FULL_SCALE_V * 65535.0).round();
        let pot = if pot.is_nan() {
            0.0
        } else {
            pot.clamp(0.0, 65535.0)
        } as u32;
        (pot << 16) | a.adc_current_bits() as u32
    }

    fn enc_pos(&self, a: &Axis) -> u32 {
        let raw = a.encoder_raw();
        let v = raw.rem_euclid(1 << 24) as u32;
        let (qa, qb) = quadrature(a.sense.encoder_counts);
        v | ((a.enc_overflow as u32) << 24) | ((qa as u32) << 28) | ((qb as u32) << 29)
    }

    fn period_fields(a: &Axis) -> (u32, bool, bool) {
        // Returns (full-cycle period ticks, overflow, direction positive).
        let v = a.sense.encoder_velocity_cps;
        const MAX: u32 = 0x03FF_FFFF;
        if v == 0.0 || !v.is_finite() {
            return (MAX, true, a.last_dir_pos);
        }
        let p = 4.0 * SYSCLK_HZ as f64 / v.abs();
        if p >= MAX as f64 {
            (MAX, true, v > 0.0)
        } else {
            (p.round() as u32, false, v > 0.0)
        }
    }

    fn enc_period(&self, a: &Axis) -> u32 {
        let (p, ovf, pos) = Self::period_fields(a);
        p | ((ovf as u32) << 31) | ((pos as u32) << 30) | ((a.dir_changed as u32) << 29)
    }

    fn enc_qtr(&self, a: &Axis, edges_ago: u32) -> u32 {
        let (p, ovf, pos) = Self::period_fields(a);
        let q = if ovf { 0x03FF_FFFF } else { (p / 4).max(1) };
        let edge = a.edge_count.wrapping_sub(edges_ago) & 0xF;
        q | (edge << 26) | ((pos as u32) << 30) | ((ovf as u32) << 31)
    }

    fn enc_running(&self, a: &Axis) -> u32 {
        let t = ticks(self.now.saturating_sub(a.last_edge));
        if t > 0x03FF_FFFF {
            0x03FF_FFFF | (1 << 31)
        } else {
            t as u32
        }
    }

    fn motor_config(&self, a: &Axis) -> u32 {
        ((a.disable_safety as u32) << 31)
            | ((a.force_disable_follower as u32) << 30)
            | (1 << 24)
            | ((a.enable_delay as u32) << 16)
            | a.current_limit as u32
    }

    fn motor_status(&self, a: &Axis) -> u32 {
        ((a.amp_on as u32) << 29)
            | ((a.enable_requested as u32) << 28)
            | (((a.ctrl_mode & 0xF) as u32) << 24)
            | (1 << 20)
            | ((a.safety_trip as u32) << 17)
            | (((a.enable_requested && !a.amp_on && self.mv_good && a.safety_trip) as u32) << 16)
            | a.dac as u32
    }

    /// Read a quadlet at 16-bit offset `addr`: the main space (channels 0..=axes), the FPGA
    /// PROM (space 2), the QLA EEPROM interface (space 3) and the Dallas buffer (space 6).
    /// Unmapped addresses read 0 (the hub, space 1, is the rig's).
    pub fn read_quadlet(&mut self, addr: u16) -> u32 {
        let space = addr >> 12;
        let chan = ((addr >> 4) & 0xFF) as usize;
        let reg = addr & 0xF;
        match space {
            0 => {}
            2 => return self.fpga_prom.data((addr & 0x3F) as usize),
            3 => {
                let Some(p) = self.qla_prom((addr >> 4) & 0xF) else {
                    return 0;
                };
                return match (addr >> 8) & 0xF {
                    0 => p.read_reg(reg),
                    1 => p.block(reg as usize),
                    _ => 0,
                };
            }
            6 => return self.dallas.data((addr & 0x3F) as usize),
            _ => return 0,
        }
        if chan == 0 {
            return match reg {
                0 => self.status(),
                1 => 0,
                2 => self.phy_data,
                3 => self.watchdog_period | ((self.watchdog_led as u32) << 31),
                4 => self.cfg.kind.hardware_version(),
                5 => self.temperature(),
                6 => self.dout as u32,
                7 => FIRMWARE_REV,
                8 => self.fpga_prom.status(),
                9 => self.fpga_prom.result(),
                10 => self.digital_inputs(),
                11 => self.ip,
                12 => self.eth_status(),
                13 => self.dallas.status(self.cfg.kind == BoardKind::Qla),
                15 => GIT_DESCRIPTION,
                _ => 0,
            };
        }
        let Some(a) = self.axes.get(chan - 1) else {
            return 0;
        };
        match reg {
            0 => self.adc(a),
            1 => ((a.ctrl_mode as u32 & 0xF) << 24) | a.dac as u32,
            4 => a.preload,
            5 => self.enc_pos(a),
            6 => self.enc_period(a),
            7 => self.enc_qtr(a, 0),
            8 => a.dout_ctrl,
            9 => self.enc_qtr(a, 5),
            10 => self.enc_running(a),
            11 => self.motor_config(a),
            12 => self.motor_status(a),
            _ => 0,
        }
    }

    fn write_dac_quadlet(&mut self, axis: usize, v: u32, now: SimTime) {
        if axis >= self.axes.len() {
            return;
        }
        if v & (1 << 29) != 0 {
            self.request_amp(axis, v & (1 << 28) != 0, now);
            if v & (1 << 28) != 0 && self.power_enable {
                self.watchdog_timeout = false;
            }
        }
        if v & (1 << 31) != 0 {
            let a = &mut self.axes[axis];
            a.dac = (v & 0xFFFF) as u16;
            a.ctrl_mode = ((v >> 24) & 0xF) as u8;
        }
    }

    /// Write a quadlet register at 16-bit offset `addr`. Returns `StatusEffect::Reboot` when the
    /// write asks for a reboot (the rig then resets the board). The caller refreshes the watchdog.
    pub(crate) fn write_quadlet(&mut self, addr: u16, v: u32, now: SimTime) -> StatusEffect {
        self.advance(now);
        let space = addr >> 12;
        let chan = ((addr >> 4) & 0xFF) as usize;
        let reg = addr & 0xF;
        match space {
            0 => {}
            3 => {
                let sub = (addr >> 8) & 0xF;
                if let Some(p) = self.qla_prom_mut((addr >> 4) & 0xF) {
                    match sub {
                        0 if reg == 0 => p.command(v),
                        1 => p.set_block(reg as usize, v),
                        _ => {}
                    }
                }
                return StatusEffect::Applied;
            }
            _ => return StatusEffect::Applied,
        }
        if chan == 0 {
            match reg {
                0 => return self.write_status(v, now, false),
                1 if v & (1 << 12) == 0 => {
                    let phy_reg = (v >> 8) & 0xF;
                    self.phy_data = if phy_reg == 0 {
                        ((self.node_id as u32) << 2) | 0x2
                    } else {
                        0
                    };
                }
                3 => {
                    self.watchdog_period = v & 0xFFFF;
                    self.watchdog_led = v & (1 << 31) != 0;
                }
                6 => {
                    let mask = ((v >> 8) & 0xFF) as u8;
                    self.dout = (self.dout & !mask) | (v as u8 & mask);
                }
                11 => {
                    // Rev 9: each board adds its id to the last octet (bits 31:24).
                    self.ip = if v == IP_UNASSIGNED {
                        v
                    } else {
                        let last = ((v >> 24) as u8).wrapping_add(self.cfg.id);
                        (v & 0x00FF_FFFF) | ((last as u32) << 24)
                    };
                }
                8 => self.fpga_prom.command(v),
                12 => self.eth_errors = 0,
                13 => self.dallas.control(v),
                _ => {}
            }
            self.advance(now);
            return StatusEffect::Applied;
        }
        let axis = chan - 1;
        if axis >= self.axes.len() {
            return StatusEffect::Applied;
        }
        match reg {
            1 => self.write_dac_quadlet(axis, v, now),
            4 => {
                let a = &mut self.axes[axis];
                a.preload = v & 0xFF_FFFF;
                a.plant_at_preload = a.sense.encoder_counts;
                a.enc_overflow = false;
            }
            8 => self.axes[axis].dout_ctrl = v,
            11 => {
                let a = &mut self.axes[axis];
                a.disable_safety = v & (1 << 31) != 0;
                a.force_disable_follower = v & (1 << 30) != 0;
                if v & (1 << 25) != 0 {
                    a.enable_delay = ((v >> 16) & 0xFF) as u8;
                }
                if v & (1 << 24) != 0 {
                    a.current_limit = (v & 0xFFFF) as u16;
                }
            }
            _ => {}
        }
        self.advance(now);
        StatusEffect::Applied
    }

    /// The wire layout of this board's Rev 8/9 real-time blocks.
    pub fn rt_layout(&self) -> RtLayout {
        match self.cfg.kind {
            BoardKind::Qla => RtLayout::QLA,
            BoardKind::Dqla => RtLayout::DQLA,
        }
    }

    /// Sample the Rev 8/9 real-time block read at time `now` and restart the timestamp counter
    /// (quadlet 0 = sysclk ticks since the previous real-time read or query, minus 1).
    pub fn rt_read(&mut self, now: SimTime) -> RtReadRepr {
        self.advance(now);
        let mut r = RtReadRepr::zeroed(self.rt_layout());
        let dt = ticks(now.saturating_sub(self.last_rt_read));
        self.last_rt_read = now;
        r.timestamp = (dt as u32).wrapping_sub(1);
        r.status = self.status();
        r.digital_inputs = self.digital_inputs();
        r.temperature = self.temperature();
        for (i, a) in self.axes.iter().enumerate().take(MAX_MOTORS) {
            r.adc[i] = self.adc(a);
            r.enc_position[i] = self.enc_pos(a);
            r.enc_period[i] = self.enc_period(a);
            r.enc_qtr1[i] = self.enc_qtr(a, 0);
            r.enc_qtr5[i] = self.enc_qtr(a, 5);
            r.enc_running[i] = self.enc_running(a);
            r.motor_status[i] = self.motor_status(a);
        }
        for a in &mut self.axes {
            a.dir_changed = false;
        }
        r
    }

    /// Checks that the board's registers hold only values their definitions allow (what the
    /// request-handler fuzz target asserts after every datagram): 24-bit encoder preloads and
    /// counts, 4-bit control modes, a 16-bit watchdog period, the interlocks (an amplifier is on
    /// only with power, motor voltage good, no safety trip and no watchdog timeout; motor
    /// voltage is good only with power and relay), the status word's identity fields and
    /// unused bits, the Ethernet status generation bits and an idle Dallas interface.
    ///
    /// # Errors
    /// A description of the first violation.
    pub fn check_invariants(&self) -> Result<(), String> {
        let id = self.cfg.id;
        let fail = |what: String| Err(format!("board {id}: {what}"));
        if self.watchdog_period > 0xFFFF {
            return fail(format!("watchdog period {:#x}", self.watchdog_period));
        }
        if self.mv_good && !(self.power_enable && self.relay) {
            return fail("motor voltage good without power and relay".into());
        }
        for (i, a) in self.axes.iter().enumerate() {
            if a.preload > 0xFF_FFFF {
                return fail(format!("axis {i}: preload {:#x}", a.preload));
            }
            if a.ctrl_mode > 0xF {
                return fail(format!("axis {i}: control mode {}", a.ctrl_mode));
            }
            if a.amp_on
                && !(a.enable_requested
                    && self.power_enable
                    && self.mv_good
                    && !a.safety_trip
                    && !self.watchdog_timeout)
            {
                return fail(format!("axis {i}: amplifier on against the interlocks"));
            }
            let enc = self.enc_pos(a);
            if enc & 0x0E00_0000 != 0 || enc & (1 << 31) != 0 {
                return fail(format!("axis {i}: encoder word {enc:#x}"));
            }
            let ms = self.motor_status(a);
            if ms & 0x00E0_0000 != 0 || ms & (1 << 31) != 0 {
                return fail(format!("axis {i}: motor status {ms:#x}"));
            }
        }
        let st = self.status();
        if st >> 28 != self.axes.len() as u32 & 0xF || (st >> 24) & 0xF != id as u32 & 0xF {
            return fail(format!("status {st:#x}: channel count / board id"));
        }
        if self.cfg.kind == BoardKind::Qla && st & (1 << 13) != 0 {
            return fail(format!("status {st:#x}: unused bit 13"));
        }
        let eth = self.eth_status();
        let gen_ok = match self.cfg.fpga {
            FpgaGen::V3 => eth >> 30 == 0b01,
            FpgaGen::V2 => eth >> 31 == 1,
        };
        if !gen_ok {
            return fail(format!("Ethernet status {eth:#x}: FPGA generation bits"));
        }
        let ds = self.dallas.status(true);
        if ds & 0x0000_FFF0 != 0 {
            return fail(format!(
                "Dallas status {ds:#x}: not idle or unused bits set"
            ));
        }
        Ok(())
    }

    /// The QLA EEPROM selected by bits 7:4 of a space-3 address (QLA: 0; DQLA: 1 and 2).
    fn qla_prom(&self, sel: u16) -> Option<&QlaProm> {
        let i = self.prom_index(sel)?;
        self.qla_proms.get(i)
    }
    fn qla_prom_mut(&mut self, sel: u16) -> Option<&mut QlaProm> {
        let i = self.prom_index(sel)?;
        self.qla_proms.get_mut(i)
    }
    fn prom_index(&self, sel: u16) -> Option<usize> {
        match (self.cfg.kind, sel) {
            (BoardKind::Qla, 0) => Some(0),
            (BoardKind::Dqla, 1 | 2) => Some(sel as usize - 1),
            _ => None,
        }
    }

    /// Apply a block write to the main space (the real-time write), given its data quadlets
    /// in order, as the firmware's write-address translation does (Rev 8+): the data is a
    /// sequence of blocks, each starting with a header `id << 8 | len` (len quadlets including
    /// the header); in a block whose header's bits 11:8 equal this board's id, quadlet k
    /// (1 ≤ k < len − 1) is written to the DAC/motor-command register of channel k and the
    /// last one to the status register (a full status write); other boards' blocks and all
    /// headers are skipped. Addresses are the firmware's 8-bit ones (they wrap). Every write
    /// refreshes the watchdog. Returns what it did.
    pub(crate) fn rt_block_write(
        &mut self,
        quadlets: impl IntoIterator<Item = u32>,
        now: SimTime,
    ) -> RtWriteEffect {
        self.advance(now);
        let mut start = 0u8;
        let mut len = 0u8;
        let mut local = false;
        let mut fx = RtWriteEffect::default();
        for (k, q) in quadlets.into_iter().enumerate() {
            let a = k as u8;
            if a == start || a == start.wrapping_add(len) {
                start = a;
                len = q as u8;
                local = ((q >> 8) & 0xF) as u8 == self.cfg.id;
                continue;
            }
            if !local {
                continue;
            }
            fx.applied = true;
            self.note_write(now);
            let addr = if a == start.wrapping_add(len).wrapping_sub(1) {
                0
            } else {
                (((a.wrapping_sub(start) & 0xF) as u16) << 4) | 1
            };
            if self.write_quadlet(addr, q, now) == StatusEffect::Reboot {
                fx.reboot = true;
            }
        }
        self.advance(now);
        fx
    }
}

/// What a real-time block write did to a board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct RtWriteEffect {
    /// A block addressed this board (its registers were written).
    pub(crate) applied: bool,
    /// Its status quadlet asked for a reboot.
    pub(crate) reboot: bool,
}

/// Quadrature (A, B) levels for an encoder count.
fn quadrature(count: i64) -> (bool, bool) {
    match count.rem_euclid(4) {
        0 => (false, false),
        1 => (true, false),
        2 => (true, true),
        _ => (false, true),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> SimTime {
        Duration::from_millis(v)
    }

    fn powered(b: &mut Board, t: SimTime) {
        b.note_write(t);
        b.write_status(0x0003_0000, t, false);
        b.write_status(0x000C_0000, t, false);
    }

    #[test]
    fn status_identifies_board() {
        let b = Board::new(BoardConfig::new(5, BoardKind::Qla));
        let s = b.status();
        assert_eq!(s >> 28, 4);
        assert_eq!((s >> 24) & 0xF, 5);
        assert_eq!(s & (1 << 18), 0);
        let d = Board::new(BoardConfig::new(3, BoardKind::Dqla));
        assert_eq!(d.status() >> 28, 8);
    }

    #[test]
    fn no_amp_without_power_and_40ms_holdoff() {
        let mut b = Board::new(BoardConfig::new(0, BoardKind::Qla));
        b.write_quadlet(3, 0, ms(0)); // watchdog off
        b.write_status(0x0000_0F0F, ms(1), false);
        b.advance(ms(100));
        assert!(!b.amp_on(0), "amp on without power");
        powered(&mut b, ms(100));
        b.write_status(0x0000_0F0F, ms(100), false);
        // mv_good rises 5 ms later; amps held off for 40 ms after that, then 2.5 ms delay.
        b.advance(ms(110));
        assert!(b.motor_voltage_good());
        assert!(!b.amp_on(0));
        b.advance(ms(146));
        assert!(!b.amp_on(0));
        b.advance(ms(148));
        assert!(b.amp_on(0) && b.amp_on(3));
        assert_eq!((b.status() >> 8) & 0xF, 0xF);
        // power off drops the amps and the requests.
        b.write_status(0x0008_0000, ms(150), false);
        assert!(!b.amp_on(0));
        b.write_status(0x000C_0000, ms(151), false);
        b.advance(ms(300));
        assert!(!b.amp_on(0), "request must not survive power off");
    }

    #[test]
    fn configurable_enable_delay() {
        let mut b = Board::new(BoardConfig::new(0, BoardKind::Qla));
        b.write_quadlet(3, 0, ms(0));
        powered(&mut b, ms(0));
        b.advance(ms(100));
        // 240 units = 5 ms on axis 1.
        b.write_quadlet(0x10 | 11, (1 << 25) | (240 << 16), ms(100));
        b.write_status(0x0000_0101, ms(100), false);
        b.advance(ms(104));
        assert!(!b.amp_on(0));
        b.advance(ms(106));
        assert!(b.amp_on(0));
        assert_eq!((b.read_quadlet(0x10 | 11) >> 16) & 0xFF, 240);
    }

    #[test]
    fn watchdog_trips_and_clears_on_enable() {
        let mut b = Board::new(BoardConfig::new(0, BoardKind::Qla));
        b.write_quadlet(3, 0x1680, ms(0));
        b.note_write(ms(0));
        powered(&mut b, ms(0));
        b.write_status(0x0000_0F0F, ms(0), false);
        for t in (10..100).step_by(10) {
            b.note_write(ms(t));
            b.advance(ms(t));
        }
        assert!(b.amp_on(2));
        b.advance(ms(119));
        assert!(!b.watchdog_timed_out());
        b.advance(ms(121));
        assert!(b.watchdog_timed_out());
        assert!(!b.amp_on(2));
        assert!(b.power_enabled(), "watchdog must not drop power");
        assert_ne!(b.status() & (1 << 23), 0);
        b.note_write(ms(140));
        b.write_status(0x0000_0F0F, ms(140), false);
        assert!(!b.watchdog_timed_out());
    }

    #[test]
    fn encoder_preload_and_overflow() {
        let mut b = Board::new(BoardConfig::new(0, BoardKind::Qla));
        let s = ActuatorSense {
            encoder_counts: 100,
            ..Default::default()
        };
        b.set_sense(0, s, ms(1), ms(1));
        assert_eq!(b.read_quadlet(0x15) & 0xFF_FFFF, 0x80_0000 + 100);
        b.write_quadlet(0x14, 0x80_0000 + 7, ms(2));
        assert_eq!(b.read_quadlet(0x15) & 0xFF_FFFF, 0x80_0007);
        b.write_quadlet(0x14, 0xFF_FFF0, ms(3));
        let s = ActuatorSense {
            encoder_counts: 120,
            ..Default::default()
        };
        b.set_sense(0, s, ms(4), ms(1));
        let v = b.read_quadlet(0x15);
        assert_ne!(v & (1 << 24), 0, "overflow sticky bit");
        assert_eq!(v & 0xFF_FFFF, (0xFF_FFF0 + 20) & 0xFF_FFFF);
        b.write_quadlet(0x14, 0x80_0000, ms(5));
        assert_eq!(b.read_quadlet(0x15) & (1 << 24), 0);
    }

    #[test]
    fn safety_trip_after_50ms() {
        let mut b = Board::new(BoardConfig::new(0, BoardKind::Qla));
        b.write_quadlet(3, 0, ms(0));
        powered(&mut b, ms(0));
        b.advance(ms(50));
        b.write_status(0x0000_0101, ms(50), false);
        b.advance(ms(60));
        assert!(b.amp_on(0));
        b.set_fault(
            0,
            AxisFault {
                current_offset_a: 1.0,
            },
        );
        for t in 61..=109 {
            b.set_sense(0, ActuatorSense::default(), ms(t), ms(1));
            b.advance(ms(t));
        }
        assert!(!b.safety_tripped(0));
        b.set_sense(0, ActuatorSense::default(), ms(111), ms(2));
        b.advance(ms(111));
        assert!(b.safety_tripped(0));
        assert!(!b.amp_on(0));
        assert_ne!(b.status() & (1 << 4), 0);
        assert_ne!(b.read_quadlet(0x1C) & (1 << 17), 0);
    }

    #[test]
    fn rt_read_layout_and_timestamp() {
        let mut b = Board::new(BoardConfig::new(2, BoardKind::Dqla));
        let _ = b.rt_read(ms(1));
        let r = b.rt_read(ms(2));
        assert_eq!(r.layout.read_quadlets(), 60);
        assert_eq!(r.timestamp, 49_152 - 1);
        assert_eq!(r.status, b.status());
        assert_eq!(r.enc_position[7] & 0xFF_FFFF, 0x80_0000);
        assert_eq!(r.adc[0] & 0xFFFF, 0x8000);
    }

    /// Quadlets of a Rev 8+ block for `id`: header, DACs, control.
    fn block(id: u32, dacs: &[u32], ctrl: u32) -> Vec<u32> {
        let mut v = vec![(id << 8) | (dacs.len() as u32 + 2)];
        v.extend_from_slice(dacs);
        v.push(ctrl);
        v
    }

    #[test]
    fn rt_block_write_walks_headers() {
        let mut b = Board::new(BoardConfig::new(1, BoardKind::Qla));
        // board 0's block (DQLA-sized) first, then ours: only ours acts.
        let mut q = block(0, &[(1 << 31) | 0x1000; 8], 0x000C_0000);
        q.extend(block(1, &[(1 << 31) | 0x9000, 0x1234, 0, 0], 0x0003_0000));
        let fx = b.rt_block_write(q, ms(1));
        assert!(fx.applied && !fx.reboot);
        assert_eq!(b.dac(0), Some(0x9000));
        assert_eq!(b.dac(1), Some(0x8000), "no valid bit: ignored");
        assert!(!b.power_enabled(), "board 0's control quadlet");
        assert_ne!(
            b.status() & (1 << 16),
            0,
            "our control quadlet closed the relay"
        );
        // a block for another board only: nothing, not even the watchdog.
        let fx = b.rt_block_write(block(2, &[(1 << 31) | 0x1000; 4], 0), ms(2));
        assert!(!fx.applied);
        assert_eq!(b.dac(0), Some(0x9000));
        // the control quadlet is a full status write: it can reboot the board.
        assert!(
            b.rt_block_write(block(1, &[0; 4], 0x0030_0000), ms(3))
                .reboot
        );
    }

    #[test]
    fn serial_numbers_and_tool_chip() {
        let mut b = Board::new(BoardConfig::new(7, BoardKind::Qla));
        b.write_quadlet(8, 0x031F_FF00, ms(0));
        assert_eq!(b.read_quadlet(8) & 0x7, 0);
        assert_eq!(b.read_quadlet(9), 64);
        let sn: Vec<u8> = (0..4)
            .flat_map(|i| b.read_quadlet(0x2000 + i).to_be_bytes())
            .collect();
        assert_eq!(&sn[..12], b"FPGA 9000-07");
        b.write_quadlet(0x3000, 0xFE00_0000 | 2, ms(0));
        let sn: Vec<u8> = (0..3)
            .flat_map(|i| b.read_quadlet(0x3100 + i).to_be_bytes())
            .collect();
        assert_eq!(&sn[..12], b"QLA 8000-071");
        assert_ne!(b.status() & (1 << 20), 0, "bidirectional DOUT");
        b.set_instrument(Some(Instrument::large_needle_driver()));
        b.write_quadlet(13, (0x80 << 16) | 2, ms(1));
        let st = b.read_quadlet(13);
        assert_eq!((st >> 24, (st >> 1) & 3, st & 0x20F1), (0x0B, 1, 0x1));
        assert_eq!(b.read_quadlet(0x6000), u32::from_be_bytes(*b"997\xFF"));
        b.reboot(ms(2));
        assert!(b.instrument().is_some(), "the instrument stays inserted");
        let d = Board::new(BoardConfig::new(2, BoardKind::Dqla));
        assert_eq!(d.qla_serial_text(1).as_deref(), Some("QLA 8000-022"));
    }

    #[test]
    fn ip_register_adds_board_id() {
        let mut b = Board::new(BoardConfig::new(3, BoardKind::Qla));
        assert_eq!(b.read_quadlet(11), IP_UNASSIGNED);
        b.write_quadlet(11, 0x6400_007F, ms(0));
        assert_eq!(b.read_quadlet(11), 0x6700_007F);
    }
}
