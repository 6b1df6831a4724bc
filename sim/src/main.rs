//! `mts-sim`: the simulated lab.
//!
//! - `mts-sim boards --arm PSM1 --arm PSM2 [--udp BASE_IP]`: serve simulated dVRK boards.
//! - `mts-sim run [--scenario FILE | --random-scenarios N] ...`: the end-to-end task.
//! - `mts-sim scenario --check FILE | --random SEED | --default`: scenario files.

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "mts-sim",
    about = "Simulated dVRK lab for multi-throw suturing"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Serve the simulated QLA/DQLA boards of the named arms until stopped.
    Boards(mts_sim::boards::cli::BoardsArgs),
    /// Run the four-throw suturing task end to end in simulation (the main job).
    Run(Box<mts_sim::run::cli::RunArgs>),
    /// Check a scenario file, or write a random or the default one.
    Scenario(mts_sim::scenario::cli::ScenarioArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Boards(args) => mts_sim::boards::cli::run(args),
        Cmd::Run(args) => mts_sim::run::cli::run(*args),
        Cmd::Scenario(args) => mts_sim::scenario::cli::run(args),
    }
}
