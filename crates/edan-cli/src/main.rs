//! The `edan` binary: the daemon, the simulation runner, replay and report, and the user
//! commands that talk to a running daemon over iceoryx2.
//!
//! Exit codes: 0 success; 1 a scenario's expectations failed or replay diverged; 2 bad
//! usage or input (a message names what is wrong); 3 no daemon is running on the
//! namespace; 4 the daemon rejected the request (the reason is printed).

mod model;
mod offline;

use clap::{CommandFactory, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "edan", version, about = "Whole-body control for the EDAN wheelchair-mounted arm", after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

const EXAMPLES: &str = "Examples:
  edan sim run assets/scenarios/whole_body_reach.toml --record run.mcap
  edan replay run.mcap --verify
  edan report run.mcap --json
  edan model --json";

#[derive(Subcommand)]
enum Cmd {
    /// Load and validate a URDF, then print the arm model: joints, limits, masses, frames,
    /// the platform parameters and the end-effector pose, M and g at a configuration.
    #[command(after_help = "Examples:\n  edan model\n  edan model --q 0,0.5,0,-1.2,0,0.8,0,0 --json\n  edan model --urdf my_robot.urdf")]
    Model {
        /// URDF file (default: the packaged assets/edan.urdf).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Arm configuration A0..A7 in rad, comma separated (default: zeros).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        q: Option<Vec<f64>>,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Simulation: run scenarios.
    #[command(subcommand)]
    Sim(SimCmd),
    /// Feed a recording's sensor frames, inputs and events through the same controller;
    /// with --verify, compare every recorded command and state bit for bit.
    #[command(after_help = "Examples:\n  edan replay run.mcap --verify")]
    Replay {
        /// The recording.
        file: PathBuf,
        /// Check every command and state; exit 1 at the first divergence.
        #[arg(long)]
        verify: bool,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Print a recording's metrics: tracking errors, odometry drift against ground truth,
    /// peak forces, deadline misses, faults.
    #[command(after_help = "Examples:\n  edan report run.mcap\n  edan report run.mcap --json | jq .metrics.odometry_drift_per_m")]
    Report {
        /// The recording.
        file: PathBuf,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Print a shell completion script.
    #[command(after_help = "Examples:\n  edan completions bash > ~/.local/share/bash-completion/completions/edan")]
    Completions {
        /// Shell.
        shell: clap_complete::Shell,
    },
}

#[derive(Subcommand)]
enum SimCmd {
    /// Run a scenario in lockstep as fast as possible; exit 0 only if its expectations hold.
    #[command(
        after_help = "Examples:\n  edan sim run assets/scenarios/following.toml\n  edan sim run assets/scenarios/manual_drive.toml --seed 7 --record drive.mcap --json"
    )]
    Run {
        /// Scenario file.
        scenario: PathBuf,
        /// Seed (default: the scenario's, else the scene's).
        #[arg(long)]
        seed: Option<u64>,
        /// Record to this MCAP file (default: <scenario name>.mcap in the current directory).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Do not record.
        #[arg(long, conflicts_with = "record")]
        no_record: bool,
        /// One JSON object with the metrics and the verdict.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let res = match cli.cmd {
        Cmd::Model { urdf, q, json } => model::model_cmd(urdf, q, json).map(|_| ExitCode::SUCCESS),
        Cmd::Sim(SimCmd::Run { scenario, seed, record, no_record, json }) => offline::sim_run(&scenario, seed, record, no_record, json),
        Cmd::Replay { file, verify, json } => offline::replay(&file, verify, json),
        Cmd::Report { file, json } => offline::report(&file, json),
        Cmd::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "edan", &mut std::io::stdout());
            Ok(ExitCode::SUCCESS)
        }
    };
    match res {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
