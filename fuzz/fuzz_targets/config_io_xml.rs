//! sawRobotIO1394 XML (Config Version 4/5) reader: never panics; what it accepts serialises,
//! and building a PSM configuration from it returns a value or a typed error.
#![no_main]
use dvrk_driver::arm::ArmConfig;
use dvrk_driver::config::{build::DvrkSources, xml};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(io) = xml::parse_io(text, "fuzz.xml") {
        serde_json::to_string(&io).expect("the model serialises");
        let _ = ArmConfig::from_dvrk(DvrkSources {
            io: (&io, "fuzz.xml"),
            robot: None,
            arm: None,
            kinematic: None,
            tool: None,
            pid: None,
        });
    }
});
