//! The other dVRK files (arm, kinematic, tool, tool index, PID, system, console) through the
//! loader that detects their kind: never panics; a tool file that loads builds a PSM with the
//! built-in IO file or is refused with a typed error.
#![no_main]
use dvrk_driver::arm::ArmConfig;
use dvrk_driver::config::{self, build::DvrkSources, io::IoConfig, Loaded};
use libfuzzer_sys::fuzz_target;

const PSM1: &str = include_str!("../../dvrk-driver/config/dvrk/jhu-dVRK/sawRobotIO1394-PSM1-28007.json");

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = config::detect(text);
    let Ok(loaded) = config::load_str(text, "fuzz.json") else {
        return;
    };
    let Ok(io) = IoConfig::from_json_str(PSM1, "psm1") else {
        return;
    };
    let src = DvrkSources {
        io: (&io, "psm1"),
        robot: None,
        arm: None,
        kinematic: None,
        tool: None,
        pid: None,
    };
    let _ = match &loaded {
        Loaded::Tool(t) => ArmConfig::from_dvrk(DvrkSources { tool: Some((t, "t")), ..src }),
        Loaded::Kinematic(k) => ArmConfig::from_dvrk(DvrkSources { kinematic: Some((k, "k")), ..src }),
        Loaded::Pid(p) => ArmConfig::from_dvrk(DvrkSources { pid: Some((p, "p")), ..src }),
        Loaded::Arm(a) => ArmConfig::from_dvrk(DvrkSources { arm: Some((a, "a")), ..src }),
        _ => return,
    };
});
