//! A mutation fuzzer for the scenario JSON on the stable toolchain (the cargo-fuzz target is
//! `fuzz/fuzz_targets/scenario.rs`; this harness needs no nightly and no instrumented OpenCV
//! build): seeded from `sim/scenarios/*.json` and random scenarios of the generator, it mutates
//! bytes (flips, inserts, deletes, splices, JSON tokens, numbers at their limits) and checks on
//! every input what the fuzz target checks: no panic; a refusal names a field; an accepted
//! scenario validates, reads back from its own JSON, and builds the world.
//!
//! `cargo run -p mts-sim --example fuzz_scenario -- [INPUTS] [SEED]`
//! (default 10 000 000 inputs, seed 1).

use mts_sim::scenario::{random::random_scenario, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TOKENS: [&str; 24] = [
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "\"",
    "null",
    "true",
    "-",
    "0",
    "1e308",
    "-1e308",
    "1e-320",
    "\"arc\"",
    "\"s\"",
    "\"points\"",
    "\"straight\"",
    "\"radius\"",
    "\"points\"",
    "\"throws\"",
    "9",
    "\"phantom\"",
    "[0.01,0.0]",
];

fn mutate(rng: &mut ChaCha8Rng, base: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
    let mut v = base.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let n = v.len().max(1);
        match rng.random_range(0..6) {
            0 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                v[i] ^= 1 << rng.random_range(0..8);
            }
            1 => {
                let i = rng.random_range(0..=v.len());
                let t = TOKENS[rng.random_range(0..TOKENS.len())];
                v.splice(i..i, t.bytes());
            }
            2 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                let j = (i + rng.random_range(1..16)).min(v.len());
                v.drain(i..j);
            }
            3 => {
                let other = &corpus[rng.random_range(0..corpus.len())];
                let a = rng.random_range(0..=other.len());
                let b = (a + rng.random_range(0..64)).min(other.len());
                let i = rng.random_range(0..=v.len());
                v.splice(i..i, other[a..b].iter().copied());
            }
            4 => {
                // replace a number by another
                let i = rng.random_range(0..n).min(v.len().saturating_sub(1));
                if let Some(start) = (i..v.len()).find(|&k| v[k].is_ascii_digit()) {
                    let end = (start..v.len())
                        .find(|&k| !(v[k].is_ascii_digit() || v[k] == b'.' || v[k] == b'e'))
                        .unwrap_or(v.len());
                    let x: f64 = match rng.random_range(0..4) {
                        0 => rng.random::<f64>() * 0.1,
                        1 => rng.random::<f64>() * 10.0,
                        2 => rng.random_range(0..20) as f64,
                        _ => 10f64.powi(rng.random_range(-320..308)),
                    };
                    v.splice(start..end, format!("{x}").bytes());
                }
            }
            _ if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                v[i] = rng.random();
            }
            _ => {}
        }
    }
    v
}

fn check(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    match Scenario::from_json(text) {
        Ok(s) => {
            s.validate().expect("a read scenario validates");
            let back = Scenario::from_json(&s.to_json()).expect("its JSON reads back");
            assert_eq!(back, s);
            let mut cfg = mts_sim::world::WorldConfig::default();
            s.configure_world(&mut cfg);
            mts_sim::world::World::new(cfg).expect("a valid scenario's world builds");
            true
        }
        Err(e) => {
            assert!(
                !e.field().is_empty() && e.to_string().contains(e.field()),
                "{e}"
            );
            false
        }
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let inputs: u64 = args
        .get(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(10_000_000);
    let seed: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut corpus: Vec<Vec<u8>> = Vec::new();
    for e in std::fs::read_dir(&dir)? {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "json") {
            corpus.push(std::fs::read(&p)?);
        }
    }
    corpus.extend((0..20).map(|k| random_scenario(k).to_json().into_bytes()));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut accepted, mut refused) = (0u64, 0u64);
    let start = std::time::Instant::now();
    for k in 0..inputs {
        let base = &corpus[rng.random_range(0..corpus.len())];
        let data = mutate(&mut rng, base, &corpus);
        let r = std::panic::catch_unwind(|| check(&data));
        match r {
            Ok(true) => accepted += 1,
            Ok(false) => refused += 1,
            Err(_) => {
                let f = format!("scenario-crash-{seed}-{k}.json");
                std::fs::write(&f, &data)?;
                anyhow::bail!("input {k} panicked: written to {f}");
            }
        }
        if (k + 1) % 1_000_000 == 0 {
            eprintln!(
                "{} inputs, {accepted} accepted, {refused} refused, {:.0} s",
                k + 1,
                start.elapsed().as_secs_f64()
            );
        }
    }
    println!(
        "{inputs} inputs (seed {seed}): {accepted} accepted, {refused} refused, no panic, {:.0} s",
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
