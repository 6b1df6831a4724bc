//! The typed register map of the FPGA1394/QLA boards (16-bit offsets in the 48-bit space).
//!
//! `addr = space << 12 | channel << 4 | reg`; channel 0 holds board registers, channel
//! `axis + 1` the per-axis registers ([`channel`]).

/// Board registers (space 0, channel 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum BoardReg {
    /// 0: status (read) / masked control (write)
    Status = 0,
    /// 1: FireWire PHY request
    PhyRequest = 1,
    /// 2: FireWire PHY data
    PhyData = 2,
    /// 3: watchdog period (counts of 5.2083 µs; 0 = off)
    Watchdog = 3,
    /// 4: hardware version (ASCII)
    HwVersion = 4,
    /// 5: temperature sensors
    Temperature = 5,
    /// 6: digital outputs
    DigitalOut = 6,
    /// 7: firmware version
    FwVersion = 7,
    /// 8: PROM status
    PromStatus = 8,
    /// 9: PROM result
    PromResult = 9,
    /// 10: digital inputs
    DigitalIn = 10,
    /// 11: IP address (first octet in bits 7:0)
    IpAddress = 11,
    /// 12: Ethernet status / control
    EthStatus = 12,
    /// 13: Dallas 1-wire status
    Dallas = 13,
    /// 14: I/O expander
    IoExpander = 14,
    /// 15: git description
    GitDescription = 15,
}

impl BoardReg {
    /// The register's 16-bit address.
    pub const fn addr(self) -> u16 {
        self as u16
    }
    /// Register for a 4-bit number.
    pub const fn from_reg(r: u16) -> Option<Self> {
        use BoardReg::*;
        Some(match r {
            0 => Status,
            1 => PhyRequest,
            2 => PhyData,
            3 => Watchdog,
            4 => HwVersion,
            5 => Temperature,
            6 => DigitalOut,
            7 => FwVersion,
            8 => PromStatus,
            9 => PromResult,
            10 => DigitalIn,
            11 => IpAddress,
            12 => EthStatus,
            13 => Dallas,
            14 => IoExpander,
            15 => GitDescription,
            _ => return None,
        })
    }
}

/// Per-axis registers (channel `axis + 1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum ChannelReg {
    /// 0: ADC (31:16 pot, 15:0 current)
    Adc = 0,
    /// 1: DAC / motor command
    Dac = 1,
    /// 4: encoder preload
    EncPreload = 4,
    /// 5: encoder position
    EncPosition = 5,
    /// 6: encoder period
    EncPeriod = 6,
    /// 7: quarter-cycle period, latest
    EncQtr1 = 7,
    /// 8: digital output control (PWM)
    DoutControl = 8,
    /// 9: quarter-cycle period, 5 edges ago
    EncQtr5 = 9,
    /// 10: running counter since last edge
    EncRunning = 10,
    /// 11: motor configuration (Rev 8+)
    MotorConfig = 11,
    /// 12: motor status (Rev 8+)
    MotorStatus = 12,
}

impl ChannelReg {
    /// Register for a 4-bit number.
    pub const fn from_reg(r: u16) -> Option<Self> {
        use ChannelReg::*;
        Some(match r {
            0 => Adc,
            1 => Dac,
            4 => EncPreload,
            5 => EncPosition,
            6 => EncPeriod,
            7 => EncQtr1,
            8 => DoutControl,
            9 => EncQtr5,
            10 => EncRunning,
            11 => MotorConfig,
            12 => MotorStatus,
            _ => return None,
        })
    }
}

/// Address of per-axis register `reg` of `axis` (0-based): `(axis + 1) << 4 | reg`.
pub const fn channel(axis: u8, reg: ChannelReg) -> u16 {
    ((axis as u16 + 1) << 4) | reg as u16
}

/// A decoded main-space (space 0) address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Address {
    /// a board register
    Board(BoardReg),
    /// a per-axis register: (0-based axis, register)
    Channel(u8, ChannelReg),
    /// hub memory, quadlet index (0x1000..0x17FF)
    Hub(u16),
    /// hub control/debug (0x1800..)
    HubControl(u16),
    /// anything else (other spaces, unused numbers)
    Other(u16),
}

impl Address {
    /// Decode the low 16 bits of an offset.
    pub const fn decode(addr: u16) -> Self {
        let space = addr >> 12;
        let ch = (addr >> 4) & 0xFF;
        let reg = addr & 0xF;
        match space {
            0 if ch == 0 => match BoardReg::from_reg(reg) {
                Some(r) => Address::Board(r),
                None => Address::Other(addr),
            },
            0 => match ChannelReg::from_reg(reg) {
                Some(r) => Address::Channel((ch - 1) as u8, r),
                None => Address::Other(addr),
            },
            1 if addr < HUB_CONTROL => Address::Hub(addr - HUB_DATA),
            1 => Address::HubControl(addr),
            _ => Address::Other(addr),
        }
    }
}

/// Offset of the real-time block read/write (main space, 0).
pub const RT_BLOCK: u64 = 0;
/// Hub memory (space 1): the broadcast-read buffer.
pub const HUB_DATA: u16 = 0x1000;
/// Start of hub control addresses.
pub const HUB_CONTROL: u16 = 0x1800;
/// Broadcast-read query (Rev 7+): qwrite `seq << 16 | board_mask` to node 0 here.
pub const BROADCAST_QUERY: u64 = 0x1800;
/// Broadcast-read query of Rev 4–6.
pub const BROADCAST_QUERY_REV4: u64 = 0xFFFF_FFFF_000F;
/// Broadcast real-time block write offset (bwrite to node 0).
pub const BROADCAST_WRITE: u64 = 0xFFFF_FFFF_0000;
/// Board-to-board hub traffic offset (dest 0xFFFF, priority 0xA).
pub const HUB_BROADCAST: u64 = 0xFFFF_FF00_1000;
/// Priority of board-to-board hub traffic.
pub const HUB_PRIORITY: u8 = 0xA;
/// Configuration ROM.
pub const CONFIG_ROM: u64 = 0xFFFF_F000_0400;

/// FPGA system clock, Hz.
pub const SYSCLK_HZ: f64 = 49.152e6;
/// Watchdog count period, s (256 / 49.152 MHz).
pub const WATCHDOG_TICK_S: f64 = 256.0 / SYSCLK_HZ;
/// Power-up watchdog value (30 ms).
pub const WATCHDOG_DEFAULT: u32 = 0x1680;
/// DAC / ADC mid-scale (0 A).
pub const DAC_ZERO: u16 = 0x8000;
/// Encoder counter offset (preload value for position 0).
pub const ENC_MIDRANGE: u32 = 0x80_0000;

/// Hardware version (register 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HwVersion {
    /// "QLA1": 4-axis QLA
    Qla1,
    /// "DQLA": two QLAs, 8 axes
    Dqla,
    /// "dRA1": dRAC (Si arms), 10 motors, 7 encoders
    Dra1,
    /// "BCFG": board configuration
    Bcfg,
    /// "TEST"
    Test,
    /// anything else
    Unknown(u32),
}

impl HwVersion {
    /// ASCII "QLA1".
    pub const QLA1: u32 = 0x514C_4131;
    /// ASCII "DQLA".
    pub const DQLA: u32 = 0x4451_4C41;
    /// ASCII "dRA1".
    pub const DRA1: u32 = 0x6452_4131;
    /// ASCII "BCFG".
    pub const BCFG: u32 = 0x4243_4647;
    /// ASCII "TEST".
    pub const TEST: u32 = 0x5445_5354;

    /// Decode register 4.
    pub const fn from_reg(v: u32) -> Self {
        match v {
            Self::QLA1 => HwVersion::Qla1,
            Self::DQLA => HwVersion::Dqla,
            Self::DRA1 => HwVersion::Dra1,
            Self::BCFG => HwVersion::Bcfg,
            Self::TEST => HwVersion::Test,
            v => HwVersion::Unknown(v),
        }
    }
    /// Encode register 4.
    pub const fn to_reg(self) -> u32 {
        match self {
            HwVersion::Qla1 => Self::QLA1,
            HwVersion::Dqla => Self::DQLA,
            HwVersion::Dra1 => Self::DRA1,
            HwVersion::Bcfg => Self::BCFG,
            HwVersion::Test => Self::TEST,
            HwVersion::Unknown(v) => v,
        }
    }
    /// (motor channels, encoder channels) of a motor board; None for others.
    pub const fn axes(self) -> Option<(u8, u8)> {
        match self {
            HwVersion::Qla1 => Some((4, 4)),
            HwVersion::Dqla => Some((8, 8)),
            HwVersion::Dra1 => Some((10, 7)),
            _ => None,
        }
    }
}

/// FPGA board generation, from register 12.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FpgaGen {
    /// V1 (FireWire only): register 12 reads 0
    V1,
    /// V2 (KSZ8851, 100 Mb): bit 31 set
    V2,
    /// V3 (two 1 Gb ports): bits 31:30 = 01
    V3,
}

impl FpgaGen {
    /// Decode register 12 (Ethernet status).
    pub const fn from_eth_status(v: u32) -> Self {
        if v == 0 {
            FpgaGen::V1
        } else if v & 0x8000_0000 != 0 {
            FpgaGen::V2
        } else if (v >> 30) == 1 {
            FpgaGen::V3
        } else {
            FpgaGen::V1
        }
    }
}

/// STATUS register (board register 0) bits, QLA Rev 8/9.
pub mod status {
    /// bit 23: watchdog timeout
    pub const WATCHDOG_TIMEOUT: u32 = 1 << 23;
    /// bit 22: quad-DAC type
    pub const DAC_TYPE: u32 = 1 << 22;
    /// bit 19: motor voltage good
    pub const MV_GOOD: u32 = 1 << 19;
    /// bit 18: power enable state (read) / power value (write)
    pub const POWER_ENABLE: u32 = 1 << 18;
    /// bit 19 in writes: mask for the power bit
    pub const POWER_MASK: u32 = 1 << 19;
    /// bit 17: safety relay feedback (read) / relay mask (write)
    pub const RELAY_FEEDBACK: u32 = 1 << 17;
    /// bit 17 in writes: mask for the relay bit
    pub const RELAY_MASK: u32 = 1 << 17;
    /// bit 16: relay command (state and write value)
    pub const RELAY: u32 = 1 << 16;
    /// bit 15: motor supply fault
    pub const MOTOR_SUPPLY_FAULT: u32 = 1 << 15;
    /// bit 14: safety-line voltage
    pub const SAFETY_VOLTAGE: u32 = 1 << 14;
    /// bit 12: I/O expander present
    pub const IO_EXPANDER: u32 = 1 << 12;
    /// bits 21:20 in writes: reboot (write 0x0030_0000)
    pub const REBOOT: u32 = 0x0030_0000;

    /// Number of channels (bits 31:28).
    pub const fn num_channels(s: u32) -> u8 {
        (s >> 28) as u8
    }
    /// Board id from the rotary switch (bits 27:24).
    pub const fn board_id(s: u32) -> u8 {
        ((s >> 24) & 0xF) as u8
    }
    /// Amplifier-on bits (11:8), one per axis (QLA).
    pub const fn amp_on(s: u32) -> u8 {
        ((s >> 8) & 0xF) as u8
    }
    /// FPGA current-safety trip bits (7:4), one per axis (QLA).
    pub const fn safety_trip(s: u32) -> u8 {
        ((s >> 4) & 0xF) as u8
    }
    /// Amplifier-enable bits (3:0) (meaningful for Rev ≤ 7).
    pub const fn amp_enable(s: u32) -> u8 {
        (s & 0xF) as u8
    }
    /// Write value: enable/disable amplifiers in `mask` (QLA: 4 bits) to `values`.
    pub const fn write_amps(mask: u8, values: u8) -> u32 {
        (((mask & 0xF) as u32) << 8) | (values & mask & 0xF) as u32
    }
    /// Write value: board power on/off.
    pub const fn write_power(on: bool) -> u32 {
        POWER_MASK | if on { POWER_ENABLE } else { 0 }
    }
    /// Write value: safety relay closed/open.
    pub const fn write_relay(on: bool) -> u32 {
        RELAY_MASK | if on { RELAY } else { 0 }
    }
}

/// DAC / motor-command quadlet (per-axis register 1, and the real-time write).
pub mod dac {
    /// bit 31: setpoint valid
    pub const VALID: u32 = 1 << 31;
    /// bit 30: data collection
    pub const DATA_COLLECT: u32 = 1 << 30;
    /// bit 29: amp-enable mask (Rev 8+)
    pub const AMP_ENABLE_MASK: u32 = 1 << 29;
    /// bit 28: amp-enable value (Rev 8+)
    pub const AMP_ENABLE: u32 = 1 << 28;

    /// A valid Rev 8+ command: `setpoint` (0x8000 = 0 A), control `mode` (0 current, 1
    /// voltage), and optionally an amplifier enable request.
    pub const fn command(setpoint: u16, mode: u8, amp_enable: Option<bool>) -> u32 {
        let en = match amp_enable {
            Some(true) => AMP_ENABLE_MASK | AMP_ENABLE,
            Some(false) => AMP_ENABLE_MASK,
            None => 0,
        };
        VALID | en | (((mode & 0xF) as u32) << 24) | setpoint as u32
    }
    /// A valid Rev 7 command: `setpoint` tagged with the board id in bits 27:24.
    pub const fn command_rev7(setpoint: u16, board_id: u8) -> u32 {
        VALID | (((board_id & 0xF) as u32) << 24) | setpoint as u32
    }
    /// Setpoint bits (15:0).
    pub const fn setpoint(q: u32) -> u16 {
        q as u16
    }
    /// Bits 27:24 (Rev 8+: control mode; Rev 7: board id).
    pub const fn mode_or_board(q: u32) -> u8 {
        ((q >> 24) & 0xF) as u8
    }
    /// Valid bit.
    pub const fn is_valid(q: u32) -> bool {
        q & VALID != 0
    }
    /// Amp-enable request, if the mask bit is set (Rev 8+).
    pub const fn amp_request(q: u32) -> Option<bool> {
        if q & AMP_ENABLE_MASK != 0 {
            Some(q & AMP_ENABLE != 0)
        } else {
            None
        }
    }
}

/// Encoder fields (per-axis registers 5, 6, 7, 9, 10).
pub mod encoder {
    /// Position count (bits 23:0, offset 0x800000).
    pub const fn count(q: u32) -> u32 {
        q & 0xFF_FFFF
    }
    /// Signed position after removing the 0x800000 offset.
    pub const fn position(q: u32) -> i32 {
        (q & 0xFF_FFFF) as i32 - 0x80_0000
    }
    /// Overflow bit (24), sticky until preload.
    pub const fn overflow(q: u32) -> bool {
        q & (1 << 24) != 0
    }
    /// Period field (25:0) of registers 6/7/9/10 (Rev 7+).
    pub const fn period(q: u32) -> u32 {
        q & 0x3FF_FFFF
    }
    /// Period overflow (bit 31).
    pub const fn period_overflow(q: u32) -> bool {
        q & (1 << 31) != 0
    }
    /// Direction bit (30) of the period registers.
    pub const fn direction(q: u32) -> bool {
        q & (1 << 30) != 0
    }
    /// Direction change (bit 29) of register 6.
    pub const fn dir_change(q: u32) -> bool {
        q & (1 << 29) != 0
    }
    /// Encoder error (bit 28) of register 6.
    pub const fn error(q: u32) -> bool {
        q & (1 << 28) != 0
    }
    /// Partial cycle (bit 27) of register 6.
    pub const fn partial(q: u32) -> bool {
        q & (1 << 27) != 0
    }
}

/// Motor status (per-axis register 12, Rev 8+).
pub mod motor_status {
    /// bit 29: amplifier on
    pub const AMP_ON: u32 = 1 << 29;
    /// bit 28: enable requested
    pub const ENABLE_REQUESTED: u32 = 1 << 28;
    /// bit 20: current-control mode
    pub const CURRENT_CONTROL: u32 = 1 << 20;
    /// bit 17: safety trip
    pub const SAFETY_TRIP: u32 = 1 << 17;
    /// bit 16: amp fault
    pub const AMP_FAULT: u32 = 1 << 16;
    /// bit 30: amp-disable error (DQLA)
    pub const AMP_DISABLE_ERROR: u32 = 1 << 30;
    /// Control mode (27:24).
    pub const fn mode(q: u32) -> u8 {
        ((q >> 24) & 0xF) as u8
    }
    /// Last setpoint (15:0).
    pub const fn setpoint(q: u32) -> u16 {
        q as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_addresses() {
        assert_eq!(channel(0, ChannelReg::Adc), 0x10);
        assert_eq!(channel(3, ChannelReg::EncPosition), 0x45);
        assert_eq!(channel(7, ChannelReg::MotorStatus), 0x8C);
        assert_eq!(
            Address::decode(0x45),
            Address::Channel(3, ChannelReg::EncPosition)
        );
        assert_eq!(Address::decode(4), Address::Board(BoardReg::HwVersion));
        assert_eq!(Address::decode(0x1003), Address::Hub(3));
        assert_eq!(Address::decode(0x1800), Address::HubControl(0x1800));
    }

    #[test]
    fn versions_and_gen() {
        assert_eq!(HwVersion::from_reg(0x514C_4131), HwVersion::Qla1);
        assert_eq!(HwVersion::from_reg(0x1234), HwVersion::Unknown(0x1234));
        assert_eq!(&HwVersion::DQLA.to_be_bytes(), b"DQLA");
        assert_eq!(FpgaGen::from_eth_status(0), FpgaGen::V1);
        assert_eq!(FpgaGen::from_eth_status(0x8000_0000), FpgaGen::V2);
        assert_eq!(FpgaGen::from_eth_status(0x4000_0000), FpgaGen::V3);
    }

    #[test]
    fn status_writes() {
        assert_eq!(
            status::write_relay(true) | status::write_power(false),
            0x000A_0000 | 0x0001_0000
        );
        assert_eq!(status::write_power(true), 0x000C_0000);
        assert_eq!(status::write_amps(0xF, 0), 0xF00);
        assert_eq!(status::board_id(0x4300_0000), 3);
        assert_eq!(encoder::position(0x80_0005), 5);
        assert_eq!(encoder::position(0x7F_FFFF), -1);
    }
}
