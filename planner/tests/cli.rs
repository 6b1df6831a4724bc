//! The `needle-plan` binary: typed errors naming the field, and a plan for the example wound.

use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_needle-plan"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run needle-plan");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_wounds_exit_2_naming_the_field() {
    for (file, field) in [
        ("examples/bad-nan.json", "depth"),
        ("examples/bad-one-point.json", "spline"),
        ("examples/bad-pitch.json", "pitch"),
        ("examples/bad-too-deep.json", "depth"),
    ] {
        let (code, _, err) = run(&[file]);
        assert_eq!(code, 2, "{file}: {err}");
        assert!(err.contains(&format!("`{field}`")), "{file}: {err}");
    }
}

#[test]
fn example_wound_gives_a_plan_and_an_svg() {
    let dir = std::env::temp_dir().join(format!("needle-plan-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("plan.json");
    let svg = dir.join("plan.svg");
    let (code, _, err) = run(&[
        "examples/wound.json",
        "--out",
        json.to_str().unwrap(),
        "--svg",
        svg.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let throws = plan["throws"].as_array().unwrap();
    assert_eq!(throws.len(), 4, "9 mm wound at 3 mm pitch");
    for t in throws {
        assert_eq!(t["status"], "Converged");
        assert_eq!(t["poses"].as_array().unwrap().len(), 21);
    }
    let svg = std::fs::read_to_string(&svg).unwrap();
    assert!(svg.starts_with("<svg") && svg.matches("<polyline").count() == 4);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn figure_4_2_pattern_comes_out_of_the_optimisation() {
    // `cargo test` builds the examples next to the test binaries' `deps` folder
    let exe = std::env::current_exe().expect("test binary path");
    let Some(example) = exe
        .parent()
        .and_then(|deps| deps.parent())
        .map(|dir| dir.join("examples").join("figure_4_2"))
        .filter(|p| p.exists())
    else {
        eprintln!("figure_4_2 example binary not built here; skipping");
        return;
    };
    let dir = std::env::temp_dir().join(format!("figure-4-2-test-{}", std::process::id()));
    let out = Command::new(example)
        .arg(&dir)
        .output()
        .expect("run figure_4_2");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("ordering TL1 > TL2 > TL3: true; SNV zero/non-zero/zero: true"),
        "{text}"
    );
    assert!(dir.join("figure-4-2.svg").exists());
    std::fs::remove_dir_all(&dir).ok();
}
