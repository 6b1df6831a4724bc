//! The other dVRK files (arm, kinematic, tool, tool index, PID, system, console, and the kinds
//! refused by name) through the loader that detects their kind: never panics; a kinematic,
//! tool, PID or arm file that loads builds a PSM with the real PSM1 28007 IO file and the
//! built-in share files for the rest, or is refused with a typed error; a PID file that loads
//! is also applied to that PSM.
#![no_main]
use dvrk_driver::arm::ArmConfig;
use dvrk_driver::config::arm::{KinematicFile, PidFile, ToolFile};
use dvrk_driver::config::{self, build::DvrkSources, io::IoConfig, system, Loaded};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

const PSM1: &str =
    include_str!("../../dvrk-driver/config/dvrk/jhu-dVRK/sawRobotIO1394-PSM1-28007.json");

/// The real files every input is combined with, read once (not per input).
struct Base {
    io: IoConfig,
    kinematic: KinematicFile,
    tool: ToolFile,
    pid: PidFile,
    arm: ArmConfig,
}

fn base() -> &'static Base {
    static BASE: OnceLock<Base> = OnceLock::new();
    BASE.get_or_init(|| {
        let share = |rel| system::builtin_share(rel).expect("a built-in share file");
        let io = IoConfig::from_json_str(PSM1, "psm1").expect("the PSM1 file loads");
        let arm = ArmConfig::from_dvrk(DvrkSources {
            io: (&io, "psm1"),
            robot: None,
            arm: None,
            kinematic: None,
            tool: None,
            pid: None,
        })
        .expect("the PSM1 file builds a PSM");
        Base {
            kinematic: KinematicFile::from_str(share("kinematic/PSM.json"), "k")
                .expect("kinematic"),
            tool: ToolFile::from_str(share("tool/LARGE_NEEDLE_DRIVER_400006.json"), "t")
                .expect("tool"),
            pid: PidFile::from_str(share("pid/sawControllersPID-PSM.json"), "p").expect("pid"),
            io,
            arm,
        }
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = config::detect(text);
    let Ok(loaded) = config::load_str(text, "fuzz.json") else {
        return;
    };
    let b = base();
    let src = DvrkSources {
        io: (&b.io, "psm1"),
        robot: None,
        arm: None,
        kinematic: Some((&b.kinematic, "k")),
        tool: Some((&b.tool, "t")),
        pid: Some((&b.pid, "p")),
    };
    let _ = match &loaded {
        Loaded::Tool(t) => ArmConfig::from_dvrk(DvrkSources {
            tool: Some((t, "fuzz")),
            ..src
        }),
        Loaded::Kinematic(k) => ArmConfig::from_dvrk(DvrkSources {
            kinematic: Some((k, "fuzz")),
            ..src
        }),
        Loaded::Pid(p) => {
            let mut arm = b.arm.clone();
            let _ = arm.apply_pid_file(p, "fuzz");
            ArmConfig::from_dvrk(DvrkSources {
                pid: Some((p, "fuzz")),
                ..src
            })
        }
        Loaded::Arm(a) => ArmConfig::from_dvrk(DvrkSources {
            arm: Some((a, "fuzz")),
            kinematic: None,
            ..src
        }),
        _ => return,
    };
});
