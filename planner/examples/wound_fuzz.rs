//! A libFuzzer-free fuzz loop for the wound JSON (the same checks as
//! `fuzz/fuzz_targets/wound.rs`, for machines without time for a cargo-fuzz build): seeded
//! mutations (byte flips, insertions, deletions, splices, JSON tokens and keys) of the example
//! wounds, each read by `WoundSpec::from_json` and laid out by `throw_specs`. Any panic is
//! caught, counted and its input printed; every refusal must name its field.
//!
//! `cargo run --release -p needle-planner --example wound_fuzz -- [inputs] [seed]`

use std::panic::{catch_unwind, AssertUnwindSafe};

use needle_planner::{throw_specs, PlanError, WoundSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SEEDS: [&str; 7] = [
    include_str!("wound.json"),
    include_str!("bad-nan.json"),
    include_str!("bad-one-point.json"),
    include_str!("bad-pitch.json"),
    include_str!("bad-too-deep.json"),
    r#"{"spline": [[0, 0, 0], [0, 0.008, 0]], "depth": 0.003, "width": 0.002, "pitch": 0.004,
 "entry": {"position": [-0.006, 0.003, 0], "tangent": [0, 0, -1], "plane_normal": [0, -1, 0]},
 "exit":  {"position": [0.006, 0.003, 0],  "tangent": [0, 0, 1],  "plane_normal": [0, -1, 0]},
 "gamma": {"start": 300, "end": 60, "ramp_length": 0.006},
 "entry_tolerance": {"position": 2e-4, "orientation": 0.05}, "exit_tolerance": {"position": 5e-4},
 "surface": {"plane": {"point": [0,0,0], "normal": [0,0,1]}},
 "obstacles": [{"sphere": {"centre": [0.0035, 0.003, -0.0055], "radius": 0.0012}},
   {"box": {"centre": [-0.004, 0.007, -0.006], "half_extents": [0.001, 0.001, 0.001], "rotation": [0, 0, 0.5]}},
   {"convex_mesh": {"vertices": [[0,0,-0.01],[0.001,0,-0.01],[0,0.001,-0.01],[0,0,-0.011]]}}],
 "throw_orientation": "follow_tangent"}"#,
    r#"{"spline": [[0, 0, 0], [0, 0.008, 0]], "depth": 0.003, "width": 0.002, "pitch": 0.004,
 "entry": {"position": [-0.006, 0.003, 0], "tangent": [0, 0, -1], "plane_normal": [0, -1, 0]},
 "exit":  {"position": [0.006, 0.003, 0],  "tangent": [0, 0, 1],  "plane_normal": [0, -1, 0]},
 "surface": {"height_field": {"origin": [-0.01, -0.004], "spacing": [0.002, 0.002], "heights": [[0,0,0],[0,0.0005,0],[0,0,0]]}},
 "throw_orientation": "constant", "gamma0": 0, "free_entry_angle": true}"#,
];

const TOKENS: [&str; 40] = [
    "0",
    "-1",
    "1e308",
    "-0.0",
    "1e-300",
    "0.003",
    "null",
    "true",
    "[]",
    "{}",
    "[0,0,0]",
    ",",
    ":",
    "\"",
    "NaN",
    "\"spline\"",
    "\"depth\"",
    "\"width\"",
    "\"pitch\"",
    "\"entry\"",
    "\"exit\"",
    "\"gamma\"",
    "\"start\"",
    "\"end\"",
    "\"ramp_length\"",
    "\"obstacles\"",
    "\"sphere\"",
    "\"box\"",
    "\"convex_mesh\"",
    "\"vertices\"",
    "\"surface\"",
    "\"plane\"",
    "\"height_field\"",
    "\"heights\"",
    "\"entry_tolerance\"",
    "\"position\"",
    "\"orientation\"",
    "\"catalogue\"",
    "\"fractions\"",
    "\"throw_orientation\"",
];

fn mutate(rng: &mut ChaCha8Rng, base: &[u8]) -> Vec<u8> {
    let mut v = base.to_vec();
    // mostly one mutation (values and keys), sometimes a few (structure)
    let n = if rng.random_range(0..4) == 0 {
        rng.random_range(2..=4)
    } else {
        1
    };
    for _ in 0..n {
        let len = v.len().max(1);
        match rng.random_range(0..6) {
            0 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                v[i] ^= 1 << rng.random_range(0..8);
            }
            1 => {
                let i = rng.random_range(0..=v.len());
                v.insert(i, rng.random());
            }
            2 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                let k = rng.random_range(1..=16).min(v.len() - i);
                v.drain(i..i + k);
            }
            3 => {
                let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                let i = rng.random_range(0..=v.len());
                v.splice(i..i, t.iter().copied());
            }
            4 if !v.is_empty() => {
                // replace a run with a token (a value or key swapped)
                let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                let i = rng.random_range(0..v.len());
                let k = rng.random_range(1..=8).min(v.len() - i);
                v.splice(i..i + k, t.iter().copied());
            }
            _ => {
                // splice in a piece of another seed
                let o = SEEDS[rng.random_range(0..SEEDS.len())].as_bytes();
                let a = rng.random_range(0..o.len());
                let b = (a + rng.random_range(1..64)).min(o.len());
                let i = rng.random_range(0..=len.min(v.len()));
                v.splice(i..i, o[a..b].iter().copied());
            }
        }
    }
    v
}

fn field_of(e: &PlanError) -> Option<String> {
    match e {
        PlanError::InvalidInput { field, .. } | PlanError::ObstacleCoversBite { field, .. } => {
            Some(field.clone())
        }
        PlanError::DepthUnreachable { field, .. } | PlanError::BiteTooWide { field, .. } => {
            Some(field.to_string())
        }
        _ => None,
    }
}

/// One input: `Err(message)` if a check fails.
fn one(data: &[u8]) -> Result<(usize, usize), String> {
    let Ok(text) = std::str::from_utf8(data) else {
        return Ok((0, 0));
    };
    let check = |e: &PlanError| match field_of(e) {
        Some(f) if !f.is_empty() && e.to_string().contains(&f) => Ok(()),
        _ => Err(format!("a refusal that names no field: {e}")),
    };
    let wound = match WoundSpec::from_json(text) {
        Ok(w) => w,
        Err(e) => return check(&e).map(|()| (0, 0)),
    };
    let again = serde_json::to_string(&wound).map_err(|e| e.to_string())?;
    let back = WoundSpec::from_json(&again).map_err(|e| format!("re-read: {e}"))?;
    if serde_json::to_string(&back).map_err(|e| e.to_string())? != again {
        return Err("JSON round trip changed the wound".into());
    }
    match throw_specs(&wound) {
        Ok(specs) => {
            for s in &specs {
                s.validate()
                    .map_err(|e| format!("laid-out throw invalid: {e}"))?;
            }
            Ok((1, 1))
        }
        Err(e) => check(&e).map(|()| (1, 0)),
    }
}

fn main() -> anyhow::Result<()> {
    let arg = |i: usize| std::env::args().nth(i);
    let inputs: u64 = arg(1).map(|s| s.parse()).transpose()?.unwrap_or(1_000_000);
    let seed: u64 = arg(2).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    std::panic::set_hook(Box::new(|_| {}));
    let (mut parsed, mut laid_out, mut failures) = (0u64, 0u64, 0u64);
    // a small evolving pool: inputs that parse become bases for further mutation
    let mut pool: Vec<Vec<u8>> = SEEDS.iter().map(|s| s.as_bytes().to_vec()).collect();
    let t0 = std::time::Instant::now();
    for i in 0..inputs {
        if i > 0 && i % 1_000_000 == 0 {
            println!(
                "{i} inputs, {:.0} s: {parsed} parsed, {laid_out} laid out, {failures} failures",
                t0.elapsed().as_secs_f64()
            );
        }
        let base = pool[rng.random_range(0..pool.len())].clone();
        let data = mutate(&mut rng, &base);
        match catch_unwind(AssertUnwindSafe(|| one(&data))) {
            Ok(Ok((p, l))) => {
                parsed += p as u64;
                laid_out += l as u64;
                if p == 1 && pool.len() < 4096 && rng.random_range(0..8) == 0 {
                    pool.push(data);
                }
            }
            Ok(Err(msg)) => {
                failures += 1;
                if failures <= 5 {
                    println!("input {i}: {msg}\n  {}", String::from_utf8_lossy(&data));
                }
            }
            Err(_) => {
                failures += 1;
                if failures <= 5 {
                    println!("input {i}: PANIC\n  {}", String::from_utf8_lossy(&data));
                }
            }
        }
    }
    println!(
        "{inputs} inputs (seed {seed}) in {:.0} s: {parsed} parsed as wounds, {laid_out} laid \
         out into throws, {failures} failures (panics or refusals without a field)",
        t0.elapsed().as_secs_f64()
    );
    if failures > 0 {
        anyhow::bail!("{failures} failures");
    }
    Ok(())
}
