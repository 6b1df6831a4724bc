//! `needle-plan`: plans every throw of a wound described in JSON and writes the plan as JSON
//! and an SVG side view.
//!
//! ```text
//! needle-plan planner/examples/wound.json --out plan.json --svg plan.svg
//! ```
//!
//! The input is a [`needle_planner::WoundSpec`] (SI units, world frame; see the crate docs for
//! the frames). Bad input and proven refusals (a certificate that no plan exists: bite too
//! wide, depth unreachable, an obstacle covering the bite) are reported as a typed error naming
//! the field, with exit status 2; a wound the planner could not plan ("not converged", with
//! every attempt listed) exits with status 3.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use needle_planner::output::{wound_svg, MultiThrowPlanJson};
use needle_planner::{plan_wound, PlanError, Settings, WoundSpec};

/// Plan suture needle paths for every throw of a wound.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// Wound description (JSON).
    wound: PathBuf,
    /// Where to write the plan (JSON); stdout if omitted.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Where to write the SVG side view.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Steps per throw (T).
    #[arg(long, default_value_t = 20)]
    steps: usize,
}

fn run(args: &Args) -> Result<(), (u8, String)> {
    let text = std::fs::read_to_string(&args.wound)
        .map_err(|e| (2, format!("cannot read {}: {e}", args.wound.display())))?;
    let wound =
        WoundSpec::from_json(&text).map_err(|e| (2, format!("{}: {e}", args.wound.display())))?;
    let settings = Settings::builder()
        .steps(args.steps)
        .build()
        .map_err(|e| (2, e.to_string()))?;
    let plan = plan_wound(&wound, &settings).map_err(|e| {
        // bad input and proven refusals name the field (2); "not converged" lists what was
        // tried (3)
        let proven = |e: &PlanError| {
            matches!(
                e,
                PlanError::InvalidInput { .. }
                    | PlanError::InvalidSettings { .. }
                    | PlanError::DepthUnreachable { .. }
                    | PlanError::BiteTooWide { .. }
                    | PlanError::ObstacleCoversBite { .. }
            )
        };
        let code = match &e {
            PlanError::ThrowFailed { source, .. } if proven(source) => 2,
            e if proven(e) => 2,
            _ => 3,
        };
        (code, format!("error: {e}"))
    })?;
    let json = serde_json::to_string_pretty(&MultiThrowPlanJson::of(&plan))
        .map_err(|e| (3, e.to_string()))?;
    match &args.out {
        Some(p) => std::fs::write(p, json)
            .map_err(|e| (3, format!("cannot write {}: {e}", p.display())))?,
        None => println!("{json}"),
    }
    if let Some(p) = &args.svg {
        std::fs::write(p, wound_svg(&plan))
            .map_err(|e| (3, format!("cannot write {}: {e}", p.display())))?;
    }
    for n in &plan.notes {
        eprintln!("note: {n}");
    }
    eprintln!(
        "{} throws, needle {:.0} mm {} circle; {}",
        plan.throws.len(),
        plan.needle.length() * 1e3,
        needle_planner::plan::fraction_name(plan.needle.arc_fraction),
        plan.throws
            .iter()
            .map(|t| format!(
                "TL {:.2} mm ({:.0} ms)",
                t.trajectory_length * 1e3,
                t.stats.solve_time * 1e3
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err((code, msg)) => {
            eprintln!("{msg}");
            ExitCode::from(code)
        }
    }
}
