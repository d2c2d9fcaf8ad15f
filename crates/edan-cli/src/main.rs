//! The `edan` binary: the daemon, the simulation runner, replay and report, and the user
//! commands that talk to a running daemon over iceoryx2.
//!
//! Exit codes: 0 success; 1 a scenario's expectations failed or replay diverged; 2 bad
//! usage or input (a message names what is wrong); 3 no daemon is running on the
//! namespace; 4 the daemon rejected the request (the reason is printed).

mod client;
mod daemon_cmd;
mod model;
mod offline;
mod tui;

use clap::{CommandFactory, Parser, Subcommand};
use edan_model::assets::Kind;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "edan", version, about = "Whole-body control for the EDAN wheelchair-mounted arm", after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

const EXAMPLES: &str = "Examples:
  edan daemon --record run.mcap &        # the simulated EDAN in the door scene, paced at real time
  edan status --watch                    # live view
  edan mode manual-base && edan teleop   # drive the chair from the keyboard
  edan shutdown
  edan sim run whole_body_reach --record run.mcap
  edan replay run.mcap --verify
  edan report run.mcap --json
  edan model --json";

#[derive(Subcommand)]
enum Cmd {
    /// Load and validate a URDF, then print the arm model: joints, limits, masses, frames,
    /// the platform parameters and the end-effector pose, M and g at a configuration.
    #[command(after_help = "Examples:\n  edan model\n  edan model --q 0,0.5,0,-1.2,0,0.8,0,0 --json\n  edan model --urdf my_robot.urdf")]
    Model {
        /// URDF file (default: the packaged edan.urdf).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Arm configuration A0..A7 in rad, comma separated (default: zeros).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        q: Option<Vec<f64>>,
        #[command(flatten)]
        out: Output,
    },
    /// Run the whole-body controller at 1 kHz with its iceoryx2 services and recorder.
    #[command(
        after_help = "Examples:\n  edan daemon\n  edan daemon --scene open_floor --record run.mcap\n  edan daemon --realtime --namespace lab\n  edan daemon --pace 0 --max-ticks 10000 --record fast.mcap\n\nAccess: the daemon's files are in its user's runtime directory: $EDAN_RUNTIME_DIR, else\n$XDG_RUNTIME_DIR/edan, else /tmp/edan-<uid> (iceoryx2's tree and a fresh key,\n<namespace>.key, readable by its own user only, or also by the group named in the\nconfiguration's daemon.access_group). Every request and teleop frame is signed with the key;\na client that cannot read it cannot command the robot, and its frames are refused. Each\nuser's daemons and clients meet in that user's directory, so several users run daemons on\none machine, on the same namespace names too (assets/systemd/edan.service: a shared one)."
    )]
    Daemon {
        /// Configuration file (default: the packaged edan.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Namespace (overrides the configuration's daemon.namespace).
        #[arg(long)]
        namespace: Option<String>,
        /// Backend.
        #[arg(long, value_enum, default_value = "sim")]
        backend: BackendArg,
        /// Scene of the simulated backend, a file or a packaged name (default: the
        /// configuration's [backend.sim] scene).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Record every channel to this MCAP file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Lockstep clock (the default): tick k from tick k's sensor frame.
        #[arg(long, conflicts_with = "realtime")]
        lockstep: bool,
        /// Wall-clock mode: absolute deadlines, SCHED_FIFO and mlockall when permitted.
        #[arg(long)]
        realtime: bool,
        /// Lockstep pace relative to real time (0: as fast as possible).
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        pace: f64,
        /// Stop after this many ticks.
        #[arg(long)]
        max_ticks: Option<u64>,
        /// Seed of the simulated world (default: the scene's).
        #[arg(long)]
        seed: Option<u64>,
        /// Inject the simulated hardware faults of this file (`[[fault]]` tables as in
        /// scenarios, times from the daemon's start; RELIABILITY.md).
        #[arg(long)]
        faults: Option<PathBuf>,
        /// Serve the live view (Foxglove's WebSocket protocol: the recording's channels while
        /// the robot runs) on HOST:PORT; port 0 picks a free one, printed at start.
        #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
        foxglove: Option<String>,
        /// Record in ROS 2 form: rosbag2's MCAP profile, every channel CDR with its ROS 2
        /// definition (tf2_msgs, sensor_msgs, foxglove_msgs, and edan_msgs: `edan msgs`), so
        /// `ros2 bag` and rosbag2 readers open the file; edan reads both forms.
        #[arg(long)]
        ros2: bool,
    },
    /// Where the packaged URDF, configuration, scenes, scenarios and tasks are, and their
    /// names (`edan sim run door`, `edan daemon --scene open_floor`).
    #[command(
        after_help = "Examples:\n  edan assets\n  edan assets --export my-assets   # copies to edit; EDAN_ASSETS=my-assets uses them all"
    )]
    Assets {
        /// Copy the packaged files into this (new or empty) directory.
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
    },
    /// The ROS 2 definitions of the edan_msgs types the recordings use; --export writes the
    /// edan_msgs package (package.xml, CMakeLists.txt, msg/*.msg), for colcon, so ROS 2
    /// tools decode a --ros2 recording with the package built.
    #[command(
        after_help = "Examples:\n  edan msgs\n  edan msgs --export ~/ros2_ws/src   # then: cd ~/ros2_ws && colcon build --packages-select edan_msgs"
    )]
    Msgs {
        /// Write the package into DIR/edan_msgs (its generated files are replaced).
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
    },
    /// Show the daemon's mode, task, chair and hand, loop statistics and faults.
    #[command(after_help = "Examples:\n  edan status\n  edan status --json\n  edan status --watch")]
    Status {
        #[command(flatten)]
        ns: Ns,
        #[command(flatten)]
        out: Output,
        /// Live terminal view (q quits).
        #[arg(long, conflicts_with = "json")]
        watch: bool,
    },
    /// Switch the operating mode.
    #[command(after_help = "Examples:\n  edan mode whole-body\n  edan mode hold --json")]
    Mode {
        /// hold, manual-arm, manual-base, whole-body or following.
        #[arg(value_parser = ["hold", "manual-arm", "manual-base", "whole-body", "following"])]
        mode: String,
        #[command(flatten)]
        ns: Ns,
        #[command(flatten)]
        out: Output,
    },
    /// Start or cancel a shared-control task.
    #[command(
        after_help = "Examples:\n  edan task door\n  edan task cancel\n\nThe daemon's configuration lists its tasks (daemon.tasks); the packaged one has `door`."
    )]
    Task {
        /// A configured task's name, or `cancel`.
        task: String,
        #[command(flatten)]
        ns: Ns,
        #[command(flatten)]
        out: Output,
    },
    /// Press the head switch (toggles what the 3D input drives).
    Switch {
        #[command(flatten)]
        ns: Ns,
        #[command(flatten)]
        out: Output,
    },
    /// Emergency stop: chair to neutral, arm held; latched until `edan reset`.
    Estop {
        #[command(flatten)]
        ns: Ns,
        #[command(flatten)]
        out: Output,
    },
    /// Release an emergency stop or clear a latched fault.
    Reset {
        #[command(flatten)]
        ns: Ns,
        #[command(flatten)]
        out: Output,
    },
    /// Stop the daemon (the robot is brought to its safe state, the recording finished).
    Shutdown {
        #[command(flatten)]
        ns: Ns,
        #[command(flatten)]
        out: Output,
    },
    /// Keyboard teleop in raw mode (key map on screen), or scripted lines with --stdin.
    #[command(
        after_help = "Examples:\n  edan teleop\n  printf 'mode manual-base\\naxes 0.5 0 0\\nsleep 2\\nzero\\n' | edan teleop --stdin\n\nLines: axes X Y Z (each in [-1, 1]) | zero | switch | mode NAME | estop | reset | sleep SECONDS"
    )]
    Teleop {
        #[command(flatten)]
        ns: Ns,
        /// Read commands from stdin, one per line.
        #[arg(long)]
        stdin: bool,
    },
    /// Simulation: run scenarios.
    #[command(subcommand)]
    Sim(SimCmd),
    /// The paper's door task in the simulator: open the door, drive through; a progress bar,
    /// a summary of the phases, the recording (door.mcap).
    #[command(after_help = "Examples:\n  edan demo\n  edan demo --seed 3 --record /tmp/door.mcap\n  edan demo --json")]
    Demo {
        /// Another scenario than the packaged door scenario (a file or a packaged name).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Seed (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// Where to write the recording (default: door.mcap here).
        #[arg(long)]
        record: Option<PathBuf>,
        #[command(flatten)]
        view: offline::View,
        #[command(flatten)]
        out: Output,
    },
    /// The door task over seeded variations (door 0.3 m nearer or farther, 0.2 m to either
    /// side, rotated up to ±10°, a leaf 0.93-1.05 m wide, the lever 0.85-1.05 m high, depth
    /// noise, hinge friction, a closer on half of them), each run on its own plant; the
    /// success rate and the mean task time. Exit 0 only if every run succeeds.
    #[command(
        after_help = "Examples:\n  edan sweep --runs 50 --jobs 2\n  edan sweep --runs 10 --seed 7 --json\n  edan sweep --only 30 --record failures   # one variation again, recorded\n  edan sweep --runs 500 --shard 3/10 --json > shard3.json   # one job of a job array\n  edan sweep --runs 500 --shard 3/10 --list   # what that job would run\n\nShards: --shard I/N runs the variations whose index k has k mod N = I, each the same\nvariation (door, seed, noise) as in the whole sweep, so the N shards' rows together are the\nwhole sweep's; exit 0 only if every run of the shard succeeds."
    )]
    Sweep {
        /// Another scenario than the packaged door scenario (a file or a packaged name).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Number of variations.
        #[arg(long, default_value_t = 50)]
        runs: u32,
        /// Seed of the variations.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Parallel runs.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Run only this variation (its index in the table), e.g. to look at a failure.
        #[arg(long, value_name = "INDEX")]
        only: Option<u32>,
        /// Record every run to DIR/run_<index>.mcap.
        #[arg(long, value_name = "DIR")]
        record: Option<PathBuf>,
        /// The share of doors with a closer (10-25 N·m), 0 to 1.
        #[arg(long, value_name = "SHARE", default_value_t = 0.5)]
        closer_share: f64,
        /// Run one shard of the sweep: the variations k with k mod N = I (0 <= I < N).
        #[arg(long, value_name = "I/N", value_parser = parse_shard, conflicts_with = "only")]
        shard: Option<(u32, u32)>,
        /// Print the variations that would run (index, seed, door) and exit.
        #[arg(long)]
        list: bool,
        /// Every run on the scene's own robot, the one the controller's model describes. By
        /// default each run is on its own robot too: a plant drawn with the run's seed from
        /// the scene's [plant] ranges, or the typical spread of a built robot (`edan plants`).
        #[arg(long)]
        nominal_robot: bool,
        /// Calibrate each run's robot first, as a new chair is before use: its odometry, then
        /// its input map (`edan calibrate odometry --sim`, `edan calibrate chair`); the run
        /// uses both.
        #[arg(long, conflicts_with = "nominal_robot")]
        calibrate: bool,
        #[command(flatten)]
        out: Output,
    },
    /// A scenario over seeded plants: each run on a robot drawn from the scene's [plant]
    /// ranges (or the typical spread of a built EDAN: link masses ±10 %, friction ±40 %,
    /// torque sensor offsets, tyre radii and track ±1 %, the power module's gains ±15 % and
    /// ramps ±20 %, its input map's deadband, curve and speeds) that the controller does not
    /// know; each expectation's median and worst.
    /// Exit 0 only if every run meets its scenario's expectations.
    #[command(
        after_help = "Examples:\n  edan plants odometry --runs 20        # Fig. 4 on 20 chairs\n  edan plants velocity_tracking --runs 20 --json\n  edan plants following --runs 20 --seed 3"
    )]
    Plants {
        /// Scenario: a file, or the name of a packaged one.
        scenario: PathBuf,
        /// Number of plants.
        #[arg(long, default_value_t = 20)]
        runs: u32,
        /// Seed of the plants (run k has seed + k).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Parallel runs.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Calibrate each plant's odometry and then its input map first (`edan calibrate
        /// odometry --sim`, `edan calibrate chair`), as on a new chair, and run with both.
        #[arg(long)]
        calibrate: bool,
        #[command(flatten)]
        out: Output,
    },
    /// Calibrate a chair (`edan calibrate odometry`, `edan calibrate chair`).
    #[command(subcommand)]
    Calibrate(CalibrateCmd),
    /// A long lockstep run of mixed modes and tasks; memory, tick work and recorder drops
    /// per simulated minute (RELIABILITY.md).
    #[command(after_help = "Examples:\n  edan soak --minutes 60 --record soak.mcap\n  edan soak --minutes 2 --json")]
    Soak {
        /// Simulated minutes (1-60).
        #[arg(long, default_value_t = 60)]
        minutes: u64,
        /// Record every channel to this MCAP file.
        #[arg(long)]
        record: Option<PathBuf>,
        #[command(flatten)]
        out: Output,
    },
    /// Feed a recording's sensor frames, inputs and events through the same controller;
    /// with --verify, compare every recorded command and state bit for bit.
    #[command(
        after_help = "Examples:\n  edan replay run.mcap --verify\n\nExit: 0 identical over a whole file; 1 diverged, or a channel replay needs (/sensor, /input,\n/command, /state) has no message (named); 5 identical over what was read of a cut or damaged\nfile (the JSON's `truncated` says where reading stopped)."
    )]
    Replay {
        /// The recording.
        file: PathBuf,
        /// Check every command and state; exit 1 at the first divergence.
        #[arg(long)]
        verify: bool,
        #[command(flatten)]
        out: Output,
    },
    /// Print a recording's metrics: tracking errors, odometry drift against ground truth,
    /// peak forces, deadline misses, faults.
    #[command(
        after_help = "Examples:\n  edan report run.mcap\n  edan report run.mcap --json | jq .metrics.odometry_drift_per_m\n\nExit: 0 a whole file; 1 a channel the report needs (/sensor, /command, /state) has no message\n(named, and `missing` in the JSON); 5 the file is cut or damaged: the metrics cover what was\nread, `truncated` in the JSON says where reading stopped."
    )]
    Report {
        /// The recording.
        file: PathBuf,
        #[command(flatten)]
        out: Output,
    },
    /// Print a shell completion script.
    #[command(after_help = "Examples:\n  edan completions bash > ~/.local/share/bash-completion/completions/edan")]
    Completions {
        /// Shell.
        shell: clap_complete::Shell,
    },
    /// Write the manual pages (roff): edan.1 and one page per command (edan-daemon.1, …).
    #[command(
        after_help = "Examples:\n  edan man ~/.local/share/man/man1 && man edan-sweep\n  edan man /tmp/man && man -l /tmp/man/edan.1"
    )]
    Man {
        /// Directory to write the pages to (created if missing).
        dir: PathBuf,
    },
}

/// How results are printed (every command that reports has it).
#[derive(clap::Args)]
struct Output {
    /// Machine-readable output (one JSON object).
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct Ns {
    /// Namespace of the daemon.
    #[arg(long, default_value = "edan", env = "EDAN_NAMESPACE")]
    namespace: String,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum BackendArg {
    /// The simulator inside the daemon.
    Sim,
    /// The simulator as its own process.
    SimProcess,
    /// No robot: commands echoed as states (the daemon and the CLI without hardware or simulator).
    Loopback,
}

#[derive(Subcommand)]
enum CalibrateCmd {
    /// The odometry's tyre radii and track: from a straight run and a turn on the spot
    /// measured on the floor by hand (a tape measure from a start mark), or driven on the
    /// simulated chair (--sim, the floor's readings from the simulator's final pose). Prints
    /// the [hardware.odometry] table for the configuration.
    #[command(
        after_help = "By hand, on the chair (manual-base mode, `edan status` for the odometry):\n  1. Mark the floor under the chair's reference point and along its heading. Drive straight\n     ahead 5 m or more; note the odometry's distance and heading change; measure the\n     distance along the start heading and the lateral offset (left positive).\n  2. Drive back, set the calibration printed so far aside, and turn on the spot two turns\n     or more; note the odometry's angle; count the turns and measure the final heading.\n\nExamples:\n  edan calibrate odometry --straight-odometry 5.02 --straight-floor 4.97,0.06 --spin-odometry 720 --spin-floor 711\n  edan calibrate odometry --sim --typical-plant --seed 3"
    )]
    Odometry {
        /// Drive both runs on the simulated chair instead of taking measurements.
        #[arg(long, conflicts_with_all = ["straight_odometry", "straight_floor", "spin_odometry", "spin_floor"])]
        sim: bool,
        /// The simulated world (--sim; default open_floor).
        #[arg(long, requires = "sim")]
        scene: Option<PathBuf>,
        /// The configuration the readings were taken with (default: the packaged one): its
        /// URDF's track, and its [hardware.odometry], which the result composes with (by hand:
        /// the odometry read was already calibrated by it) or drives with (--sim).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Seed of the simulated chair (--sim).
        #[arg(long, requires = "sim")]
        seed: Option<u64>,
        /// A chair that is not its URDF (--sim): a plant drawn with the seed from the typical
        /// spread of a built EDAN, when the scene has no [plant] table.
        #[arg(long, requires = "sim")]
        typical_plant: bool,
        /// Straight run: the odometry's distance, m.
        #[arg(long, value_name = "M", required_unless_present = "sim")]
        straight_odometry: Option<f64>,
        /// Straight run: the odometry's heading change, degrees.
        #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_negative_numbers = true)]
        straight_heading: f64,
        /// Straight run: measured on the floor, the distance along the start heading and the
        /// lateral offset (left positive), m.
        #[arg(long, value_name = "X,Y", value_delimiter = ',', allow_negative_numbers = true, required_unless_present = "sim")]
        straight_floor: Option<Vec<f64>>,
        /// Turn on the spot: the odometry's angle, degrees (left positive).
        #[arg(long, value_name = "DEG", allow_negative_numbers = true, required_unless_present = "sim")]
        spin_odometry: Option<f64>,
        /// Turn on the spot: the turned angle measured on the floor, degrees.
        #[arg(long, value_name = "DEG", allow_negative_numbers = true, required_unless_present = "sim")]
        spin_floor: Option<f64>,
        #[command(flatten)]
        out: Output,
    },
    /// The chair's input map (deadband, shaping, full-scale speeds, turn at speed): a
    /// staircase of analog commands held open loop on the simulated chair with the arm braked,
    /// each level's steady speed from the wheel encoders, then a least-squares fit. Prints the
    /// [hardware.chair_map] table for the configuration (run `edan calibrate odometry` first:
    /// the speeds are read through its wheel radii and track).
    #[command(after_help = "By hand, on the chair (a free, level floor, a tape and a stopwatch):
  max_forward / max_reverse: time the chair over 5 m at full deflection, forward and back
  max_turn: time three turns on the spot at full deflection
  turn_at_max_speed: the yaw rate at full forward deflection with the stick half to a side,
    over the yaw rate standing at the same deflection
  deadband: the smallest deflection that moves the chair; shaping_exponent: the R-net's
    programming tool shows the curve
  and write them into [hardware.chair_map].

Examples:
  edan calibrate chair --typical-plant --seed 3
  edan calibrate chair --config my_edan.toml --json")]
    Chair {
        /// The simulated world (default open_floor: the staircase drives about 12 m forward
        /// and 4 m back).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// The configuration whose analog port, encoders and odometry calibration are used
        /// (default: the packaged one).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Seed of the simulated chair.
        #[arg(long)]
        seed: Option<u64>,
        /// A chair that is not its URDF and whose R-net is programmed otherwise than the
        /// configuration says: a plant drawn with the seed from the typical spread of a built
        /// EDAN, when the scene has no [plant] table.
        #[arg(long)]
        typical_plant: bool,
        #[command(flatten)]
        out: Output,
    },
}

#[derive(Subcommand)]
enum SimCmd {
    /// Run a scenario in lockstep as fast as possible; exit 0 only if its expectations hold.
    #[command(
        after_help = "Examples:\n  edan sim run following\n  edan sim run assets/scenarios/manual_drive.toml --seed 7 --record drive.mcap --json"
    )]
    Run {
        /// Scenario: a file, or the name of a packaged one (`edan assets` lists them).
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
        #[command(flatten)]
        view: offline::View,
        #[command(flatten)]
        out: Output,
        /// Where the simulator runs: in this process, or as its own process.
        #[arg(long, value_enum, default_value = "sim")]
        backend: BackendArg,
    },
    /// Serve the simulated world to a daemon on a namespace (what `--backend sim-process`
    /// starts; run it by hand to keep the simulator in a terminal of its own).
    #[command(
        after_help = "Examples:\n  edan sim serve --namespace lab --scene door &\n  edan daemon --namespace lab --backend sim-process"
    )]
    Serve {
        #[command(flatten)]
        ns: Ns,
        /// Scene, a file or a packaged name (default: the packaged door scene).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Seed (default: the scene's).
        #[arg(long)]
        seed: Option<u64>,
        /// The scripted user of this scenario acts on the simulated devices.
        #[arg(long)]
        scenario: Option<PathBuf>,
    },
}

/// `edan man DIR`: every page, named as `man` looks them up (`edan-sim-run.1`).
fn write_man_pages(dir: &std::path::Path) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    clap_mangen::generate_to(Cli::command(), dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    let n = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok()).filter(|e| e.path().extension().is_some_and(|x| x == "1")).count())
        .unwrap_or(0);
    println!("{n} manual pages in {}", dir.display());
    Ok(ExitCode::SUCCESS)
}

/// A scenario or scene argument (`what`: its name on the command line): the file when it
/// exists, else the packaged one of that name.
fn named(kind: Kind, p: PathBuf, what: &str) -> anyhow::Result<PathBuf> {
    edan_model::assets::find(kind, &p).map_err(|e| anyhow::anyhow!("{what}: {e}"))
}

fn named_opt(kind: Kind, p: Option<PathBuf>, what: &str) -> anyhow::Result<Option<PathBuf>> {
    p.map(|p| named(kind, p, what)).transpose()
}

/// `edan assets`: where the packaged files are and their names; `--export DIR` copies them
/// (to edit, then use by path or with EDAN_ASSETS=DIR).
fn assets_cmd(export: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    use edan_model::assets;
    let root = assets::root()?;
    if let Some(dir) = export {
        if dir.exists() && std::fs::read_dir(&dir).map(|mut d| d.next().is_some()).unwrap_or(true) {
            anyhow::bail!("--export {}: the directory exists and is not empty (nothing written)", dir.display());
        }
        let mut n = 0;
        for (rel, bytes) in edan_assets::FILES {
            let p = dir.join(rel);
            let parent = p.parent().unwrap_or(&dir);
            std::fs::create_dir_all(parent).map_err(|e| anyhow::anyhow!("--export: {}: {e}", parent.display()))?;
            std::fs::write(&p, bytes).map_err(|e| anyhow::anyhow!("--export: {}: {e}", p.display()))?;
            n += 1;
        }
        println!("{n} files in {} (use them by path, or all of them with EDAN_ASSETS={})", dir.display(), dir.display());
        return Ok(ExitCode::SUCCESS);
    }
    println!("packaged assets: {} ({})", root.display(), assets::origin()?);
    for (kind, label) in [(Kind::Scenario, "scenarios"), (Kind::Scene, "scenes"), (Kind::Task, "tasks")] {
        println!("  {label}: {}", assets::names(kind).join(", "));
    }
    Ok(ExitCode::SUCCESS)
}

fn msgs_cmd(export: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    use edan_runtime::ros2;
    match export {
        Some(dir) => {
            let root = dir.join("edan_msgs");
            let files = ros2::edan_msgs_package();
            for (rel, text) in &files {
                let p = root.join(rel);
                let parent = p.parent().unwrap_or(&root);
                std::fs::create_dir_all(parent).map_err(|e| anyhow::anyhow!("--export: {}: {e}", parent.display()))?;
                std::fs::write(&p, text).map_err(|e| anyhow::anyhow!("--export: {}: {e}", p.display()))?;
            }
            println!("edan_msgs: {} files in {} (colcon build --packages-select edan_msgs)", files.len(), root.display());
        }
        None => {
            for d in ros2::edan_msgs() {
                println!("# {}\n{}", d.type_name, d.text);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `I/N` of `--shard`: shard I of N, 0 <= I < N.
fn parse_shard(s: &str) -> Result<(u32, u32), String> {
    let (i, n) = s.split_once('/').ok_or_else(|| format!("{s:?}: expected I/N, e.g. 0/4"))?;
    let i: u32 = i.trim().parse().map_err(|_| format!("{s:?}: I is not a whole number"))?;
    let n: u32 = n.trim().parse().map_err(|_| format!("{s:?}: N is not a whole number"))?;
    if n == 0 || i >= n {
        return Err(format!("{s:?}: expected 0 <= I < N"));
    }
    Ok((i, n))
}

fn main() -> ExitCode {
    // A closed pipe (`edan report run.mcap | head`) ends the program quietly, as other
    // command-line tools do, instead of a panic in `println!`.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    // The packaged assets travel in the binary: `edan demo` and `edan sim run door` work with
    // no checkout present (edan_model::assets).
    edan_model::assets::embed(edan_assets::tree());
    let cli = Cli::parse();
    let res = match cli.cmd {
        Cmd::Model { urdf, q, out: Output { json } } => model::model_cmd(urdf, q, json).map(|_| ExitCode::SUCCESS),
        Cmd::Daemon { config, namespace, backend, scene, record, lockstep: _, realtime, pace, max_ticks, seed, faults, foxglove, ros2 } => {
            let backend = match backend {
                BackendArg::Sim => daemon_cmd::Backend::Sim,
                BackendArg::SimProcess => daemon_cmd::Backend::SimProcess,
                BackendArg::Loopback => daemon_cmd::Backend::Loopback,
            };
            // The loopback backend has no world: daemon() refuses --scene there, whatever it names.
            let scene = if matches!(backend, daemon_cmd::Backend::Loopback) { Ok(scene) } else { named_opt(Kind::Scene, scene, "--scene") };
            match scene {
                Ok(scene) => {
                    let out = daemon_cmd::Out { record, foxglove, ros2 };
                    daemon_cmd::daemon(config, namespace, backend, scene, out, realtime, pace, max_ticks, seed, faults)
                }
                Err(e) => Err(e),
            }
        }
        Cmd::Status { ns, out: Output { json }, watch } => client::status(&ns.namespace, json, watch),
        Cmd::Mode { mode, ns, out: Output { json } } => {
            let m = edan_runtime::Mode::from_name(&mode).expect("clap checked the name");
            client::send(&ns.namespace, edan_runtime::Event::new(edan_runtime::EventKind::SetMode, m as u8), &format!("mode {mode}"), json)
        }
        Cmd::Task { task, ns, out: Output { json } } => {
            let req = if task == "cancel" {
                edan_runtime::ControlRequest::new(edan_runtime::Event::new(edan_runtime::EventKind::TaskCancel, 0))
            } else {
                match edan_runtime::ControlRequest::start_task(&task) {
                    Some(r) => r,
                    None => {
                        eprintln!("error: task name {task:?}: expected 1 to 32 bytes");
                        return ExitCode::from(2);
                    }
                }
            };
            client::send_request(&ns.namespace, req, &format!("task {task}"), json)
        }
        Cmd::Switch { ns, out: Output { json } } => {
            client::send(&ns.namespace, edan_runtime::Event::new(edan_runtime::EventKind::HeadSwitch, 0), "switch", json)
        }
        Cmd::Estop { ns, out: Output { json } } => {
            client::send(&ns.namespace, edan_runtime::Event::new(edan_runtime::EventKind::Estop, 0), "estop", json)
        }
        Cmd::Reset { ns, out: Output { json } } => {
            client::send(&ns.namespace, edan_runtime::Event::new(edan_runtime::EventKind::Reset, 0), "reset", json)
        }
        Cmd::Shutdown { ns, out: Output { json } } => {
            client::send(&ns.namespace, edan_runtime::Event::new(edan_runtime::EventKind::Shutdown, 0), "shutdown", json)
        }
        Cmd::Teleop { ns, stdin } => {
            if stdin {
                client::teleop_stdin(&ns.namespace)
            } else {
                match client::connect(&ns.namespace) {
                    Ok(Ok(c)) => tui::teleop(&c),
                    Ok(Err(code)) => Ok(code),
                    Err(e) => Err(e),
                }
            }
        }
        Cmd::Sim(SimCmd::Run { scenario, seed, record, no_record, view, out: Output { json }, backend }) => match backend {
            BackendArg::Loopback => Err(anyhow::anyhow!("--backend loopback: a scenario runs on the simulator (sim or sim-process)")),
            b => named(Kind::Scenario, scenario, "scenario")
                .and_then(|s| offline::sim_run(&s, seed, record, no_record, view, json, matches!(b, BackendArg::SimProcess))),
        },
        Cmd::Sim(SimCmd::Serve { ns, scene, seed, scenario }) => named_opt(Kind::Scene, scene, "--scene")
            .and_then(|scene| Ok((scene, named_opt(Kind::Scenario, scenario, "--scenario")?)))
            .and_then(|(scene, scenario)| daemon_cmd::serve(&ns.namespace, scene, seed, scenario)),
        Cmd::Demo { scenario, seed, record, view, out: Output { json } } => {
            named_opt(Kind::Scenario, scenario, "--scenario").and_then(|s| offline::demo(s, seed, record, view, json))
        }
        Cmd::Sweep {
            scenario,
            runs,
            seed,
            jobs,
            only,
            record,
            closer_share,
            shard,
            list,
            nominal_robot,
            calibrate,
            out: Output { json },
        } => {
            let pick = offline::SweepPick { only, shard, list, plants: !nominal_robot, calibrate };
            named_opt(Kind::Scenario, scenario, "--scenario")
                .and_then(|s| offline::sweep(s, runs, seed, jobs, pick, record, closer_share, json))
        }
        Cmd::Plants { scenario, runs, seed, jobs, calibrate, out: Output { json } } => {
            named(Kind::Scenario, scenario, "scenario").and_then(|s| offline::plants(&s, runs, seed, jobs, calibrate, json))
        }
        Cmd::Calibrate(CalibrateCmd::Odometry {
            sim,
            scene,
            config,
            seed,
            typical_plant,
            straight_odometry,
            straight_heading,
            straight_floor,
            spin_odometry,
            spin_floor,
            out: Output { json },
        }) => {
            let measured = offline::Measured { straight_odometry, straight_heading, straight_floor, spin_odometry, spin_floor, config };
            match sim {
                true => named_opt(Kind::Scene, scene, "--scene")
                    .and_then(|scene| offline::calibrate_sim(scene, measured.config.clone(), seed, typical_plant, json)),
                false => offline::calibrate_measured(&measured, json),
            }
        }
        Cmd::Calibrate(CalibrateCmd::Chair { scene, config, seed, typical_plant, out: Output { json } }) => {
            named_opt(Kind::Scene, scene, "--scene").and_then(|scene| offline::calibrate_chair(scene, config, seed, typical_plant, json))
        }
        Cmd::Assets { export } => assets_cmd(export),
        Cmd::Msgs { export } => msgs_cmd(export),
        Cmd::Soak { minutes, record, out: Output { json } } => offline::soak(minutes, record, json),
        Cmd::Replay { file, verify, out: Output { json } } => offline::replay(&file, verify, json),
        Cmd::Report { file, out: Output { json } } => offline::report(&file, json),
        Cmd::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "edan", &mut std::io::stdout());
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Man { dir } => write_man_pages(&dir),
    };
    match res {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
