//! `mts-sim scenario`: check a scenario file, or write a random one.

use super::random::random_scenario;
use super::Scenario;
use std::path::PathBuf;

/// Options of `mts-sim scenario`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["check", "random", "default"])))]
pub struct ScenarioArgs {
    /// Validate a scenario file: prints what it describes, or the refused field (exit status 2).
    #[arg(long, value_name = "FILE")]
    pub check: Option<PathBuf>,
    /// Write the random scenario of SEED (the generator of `mts-sim run --random-scenarios`).
    #[arg(long, value_name = "SEED")]
    pub random: Option<u64>,
    /// Write the default scenario (the main job's).
    #[arg(long)]
    pub default: bool,
    /// With --random or --default: the file to write (default: standard output).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// With --check: also plan the throws with the SCP planner and say whether it plans them.
    #[arg(long)]
    pub plan: bool,
}

/// A line for people about a valid scenario.
pub fn summary(s: &Scenario) -> String {
    let shape = match (s.wound.shape, s.wound.radius) {
        (super::WoundShape::Points, _) => {
            format!("{} points", s.wound.points.iter().flatten().count())
        }
        (shape, Some(r)) => format!("{shape:?} r = {:.1} mm", r * 1e3),
        (shape, None) => format!("{shape:?}"),
    };
    format!(
        "scenario {:?}: {} wound {:.1} mm long, {} throws at {:.2} mm pitch, bite {:.1} mm, \
         depth {:.1} mm; needle {:.0} mm {}-circle; phantom tilted {:.1} deg at ({:.1}, {:.1}, \
         {:.1}) mm",
        s.name,
        shape.to_lowercase(),
        s.wound.length * 1e3,
        s.suture.throws,
        s.suture.pitch * 1e3,
        s.suture.bite_width * 1e3,
        s.suture.depth * 1e3,
        s.needle.length * 1e3,
        s.needle.arc_fraction,
        s.phantom.tilt.to_degrees(),
        s.phantom.position[0] * 1e3,
        s.phantom.position[1] * 1e3,
        s.phantom.position[2] * 1e3,
    )
}

/// Runs `mts-sim scenario`.
///
/// # Errors
/// An unwritable output file; a refused scenario exits with status 2 after printing why.
pub fn run(args: ScenarioArgs) -> anyhow::Result<()> {
    if let Some(path) = &args.check {
        match Scenario::from_file(path) {
            Ok(s) => {
                println!("{}: valid", path.display());
                println!("{}", summary(&s));
                if args.plan {
                    match super::plan_check(&s) {
                        Ok(n) => println!("planner: {n} throws planned"),
                        Err(e) => println!("planner: no plan: {e}"),
                    }
                }
                return Ok(());
            }
            Err(e) => {
                eprintln!("{}: refused: {e}", path.display());
                std::process::exit(2);
            }
        }
    }
    let s = match args.random {
        Some(seed) => random_scenario(seed),
        None => Scenario::default(),
    };
    let text = s.to_json() + "\n";
    match &args.out {
        Some(f) => {
            std::fs::write(f, text)?;
            eprintln!("wrote {}: {}", f.display(), summary(&s));
        }
        None => print!("{text}"),
    }
    Ok(())
}
