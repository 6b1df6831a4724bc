//! Scenario JSON (`mts-sim run --scenario FILE`): any bytes are either refused with an error
//! naming a field, or read as a scenario that validates, survives a round trip through JSON
//! and builds the world's phantom. Never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use mts_sim::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Scenario::from_json(text) {
        Ok(s) => {
            s.validate().expect("a read scenario validates");
            let back = Scenario::from_json(&s.to_json()).expect("its JSON reads back");
            assert_eq!(back, s);
            let mut cfg = mts_sim::world::WorldConfig::default();
            s.configure_world(&mut cfg);
            mts_sim::world::World::new(cfg).expect("a valid scenario's world builds");
        }
        Err(e) => assert!(!e.field().is_empty() && e.to_string().contains(e.field())),
    }
});
