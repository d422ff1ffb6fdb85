//! `meshgaze`: VR eye tracking to 3D mesh saliency ground truth, one command per stage.

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

mod args;
mod commands;
mod print;
mod progress;

/// Turn VR eye tracking into per-face hits and saliency ground truth on 3D meshes
/// (View Cone Sampling + manifold diffusion).
#[derive(Parser)]
#[command(name = "meshgaze", version, about, long_about = None)]
struct Cli {
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Cast a gaze recording against a mesh (VCS or SRS) and write per-face hits.
    Sample(args::SampleArgs),
    /// Per-face hits to the saliency ground truth: HCD, Euclidean or Direct (Eqs. 9-11).
    Diffuse(commands::diffuse::Args),
    /// A saliency predictor's map of a mesh: Lee et al. 2005, curvature, uniform, or a model
    /// trained by `study downstream`.
    Predict(commands::predict::Args),
    /// Score a predicted map against the ground truth: CC, KL, SIM, SE, NSS, AUC-Judd,
    /// AUC-Borji and shuffled AUC, into one JSON file.
    Eval(commands::eval::Args),
    /// Recording to finished ground truth in one go; `--compare` builds all six pipelines.
    Run(commands::run::Args),
    /// A dataset manifest to one folder and one training export per item and a dataset
    /// index; resumable, and shards may run at once into one folder.
    Batch(commands::batch::Args),
    /// Convert an eye-tracker log (a vendor format, or a lab's own logger through a log
    /// profile) to canonical CSV, with a self-check of what was read.
    Convert(commands::convert::Args),
    /// Look at a log never seen before and draft a log profile for it.
    Inspect(commands::inspect::Args),
    /// The set-up of a recording at a glance: mesh in the world, eyes, rays and hits as PLY
    /// and PNG, with the alignment report.
    Align(commands::align::Args),
    /// Simulate realistic observers looking at a mesh: a recording with known truth.
    Simulate(commands::simulate::Args),
    /// The built-in demo: a procedural scene, simulated observers, VCS and SRS.
    Demo(commands::demo::Args),
    /// Load a mesh and report its size, topology and oddities.
    Info(commands::info::Args),
    /// Render maps as a PNG figure: shaded views around the mesh with a colour bar.
    Render(commands::render::Args),
    /// Reproducible studies: the ablation on real attention fields (Table 1) and coverage by
    /// resolution (Table 2).
    Study(commands::study::Args),
    /// The double-blind rater study in the browser: trial set (init), serving (serve), report.
    Rating(commands::rating::Args),
    /// Show saliency maps on their meshes in the browser: a viewer served on 127.0.0.1.
    View(commands::view::Args),
    /// Cast gaze samples as they are recorded (UDP, WebSocket, LSL), with atomic snapshots.
    Live(commands::live::Args),
}

/// `cmd` with every option that takes a value accepting negative numbers (`--sigma -0.1` reaches
/// the range check instead of reading as an unknown flag `-0`), in every subcommand.
fn negative_numbers(cmd: clap::Command) -> clap::Command {
    let cmd = cmd.mut_args(|a| {
        if a.get_action().takes_values() {
            a.allow_negative_numbers(true)
        } else {
            a
        }
    });
    cmd.mut_subcommands(negative_numbers)
}

fn main() -> ExitCode {
    let matches = negative_numbers(Cli::command()).get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    if let Some(n) = cli.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            eprintln!("error: cannot start {n} threads: {e}");
            return ExitCode::from(2);
        }
    }
    let result = match cli.command {
        Command::Sample(a) => commands::sample::run(a),
        Command::Simulate(a) => commands::simulate::run(a),
        Command::Convert(a) => commands::convert::run(a),
        Command::Inspect(a) => commands::inspect::run(a),
        Command::Align(a) => commands::align::run(a),
        Command::Diffuse(a) => commands::diffuse::run(a),
        Command::Predict(a) => commands::predict::run(a),
        Command::Eval(a) => commands::eval::run(a),
        Command::Run(a) => commands::run::run(a),
        Command::Batch(a) => commands::batch::run(a),
        Command::Demo(a) => commands::demo::run(a),
        Command::Info(a) => commands::info::run(a),
        Command::Render(a) => commands::render::run(a),
        Command::Study(a) => commands::study::run(a),
        Command::Rating(a) => commands::rating::run(a),
        Command::View(a) => commands::view::run(a),
        Command::Live(a) => commands::live::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by ": ", leaving out a cause whose text the message already
/// holds (errors that name a file print their OS error themselves and also return it as their
/// source).
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out += ": ";
        }
        out += &text;
    }
    out
}
