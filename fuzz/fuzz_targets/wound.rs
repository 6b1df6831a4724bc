//! Wound JSON (`needle-plan`'s input): any bytes are read and laid out into throws without a
//! panic, and every refusal names the field at fault.
#![no_main]
use libfuzzer_sys::fuzz_target;
use needle_planner::{throw_specs, PlanError, WoundSpec};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let wound = match WoundSpec::from_json(text) {
        Ok(w) => w,
        Err(e) => {
            check_names_field(&e);
            return;
        }
    };
    // a wound that parses round-trips through JSON
    let again = serde_json::to_string(&wound).expect("serialise");
    let back = WoundSpec::from_json(&again).expect("re-read");
    assert_eq!(
        serde_json::to_string(&back).expect("serialise"),
        again,
        "round trip"
    );
    match throw_specs(&wound) {
        Ok(specs) => {
            for s in &specs {
                assert!(s.validate().is_ok());
            }
        }
        Err(e) => check_names_field(&e),
    }
});

fn check_names_field(e: &PlanError) {
    let field = match e {
        PlanError::InvalidInput { field, .. } => field.clone(),
        PlanError::DepthUnreachable { field, .. } | PlanError::BiteTooWide { field, .. } => {
            field.to_string()
        }
        PlanError::ObstacleCoversBite { field, .. } => field.clone(),
        other => panic!("a refusal that names no field: {other}"),
    };
    assert!(!field.is_empty(), "empty field name: {e}");
    assert!(e.to_string().contains(&field), "the message omits the field: {e}");
}
