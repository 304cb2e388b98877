//! `ehpf-sim`: run, compare, check, render and benchmark ehpf on the simulated robot.
//!
//! One clap-derived subcommand per command, each handled by one `fn` returning
//! `Result<ExitCode, Failure>`; `main` turns a [`Failure`] into exactly one line on stderr and
//! its exit status (DESIGN.md "Contracts": 0 goal reached / success, 3 not reached, 2 bad
//! input). Usage errors are folded to one line and exit 2 too; a panic, which no path should
//! reach, prints one line and exits 3.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use hal_sim::scenario::Scenario;
use hal_sim::svg::Picture;

/// Exit status for bad input (a scenario, map, argument or output path).
const EXIT_BAD_INPUT: u8 = 2;
/// Exit status when the goal is not reached, or on an internal fault.
const EXIT_NOT_REACHED: u8 = 3;

#[derive(Debug, Parser)]
#[command(
    name = "ehpf-sim",
    version,
    about = "Evolutionary harmonic potential field navigation, simulated"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Validate a scenario file and print a one-line summary.
    Check(CheckArgs),
    /// Draw a scenario's world, start and goal as SVG, before anything runs.
    Render(RenderArgs),
}

#[derive(Debug, clap::Args)]
struct CheckArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
}

#[derive(Debug, clap::Args)]
struct RenderArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// Where to write the SVG.
    #[arg(long, value_name = "FILE")]
    svg: PathBuf,
}

/// Why a command stopped: the one line for stderr and the exit status.
#[derive(Debug)]
struct Failure {
    line: String,
    status: u8,
}

impl Failure {
    /// Bad input: the line names the file, the field and what is wrong.
    fn bad_input(line: impl std::fmt::Display) -> Self {
        Self { line: line.to_string(), status: EXIT_BAD_INPUT }
    }
}

impl From<hal_sim::scenario::ScenarioError> for Failure {
    fn from(e: hal_sim::scenario::ScenarioError) -> Self {
        Self::bad_input(e)
    }
}

fn main() -> ExitCode {
    std::panic::set_hook(Box::new(|info| {
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "panic".to_owned());
        let place =
            info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        eprintln!("ehpf-sim: internal error{place}: {}", one_line(&message));
        std::process::exit(i32::from(EXIT_NOT_REACHED));
    }));
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("off")).init();

    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(&e),
    };
    let result = match cli.command {
        Command::Check(args) => check(&args),
        Command::Render(args) => render(&args),
    };
    match result {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("{}", one_line(&failure.line));
            ExitCode::from(failure.status)
        }
    }
}

/// Help and version go to stdout with status 0; any other usage error is one line, status 2.
fn usage_error(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp
        | ErrorKind::DisplayVersion
        | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                ExitCode::from(EXIT_BAD_INPUT)
            } else {
                ExitCode::SUCCESS
            }
        }
        _ => {
            let rendered = e.render().to_string();
            let first = rendered.lines().find(|l| !l.trim().is_empty()).unwrap_or("bad arguments");
            let first = first.trim().strip_prefix("error: ").unwrap_or(first.trim());
            eprintln!("ehpf-sim: {} (see ehpf-sim --help)", one_line(first));
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

/// `check SCENARIO.toml`: validate, summarise.
fn check(args: &CheckArgs) -> Result<ExitCode, Failure> {
    let scenario = Scenario::load(&args.scenario)?;
    println!("{}", scenario.summary());
    Ok(ExitCode::SUCCESS)
}

/// `render SCENARIO.toml --svg FILE`: the world before anything runs.
fn render(args: &RenderArgs) -> Result<ExitCode, Failure> {
    let scenario = Scenario::load(&args.scenario)?;
    let world = scenario.world()?;
    let svg = Picture::for_scenario(&world, &scenario).render();
    write_output(&args.svg, svg.as_bytes())?;
    println!("{}: wrote {}", args.scenario.display(), args.svg.display());
    Ok(ExitCode::SUCCESS)
}

/// Writes an output file; a path that cannot be written is bad input naming the file.
fn write_output(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    std::fs::write(path, bytes)
        .map_err(|e| Failure::bad_input(format_args!("{}: cannot write: {e}", path.display())))
}

/// `text` folded onto one line.
fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}
