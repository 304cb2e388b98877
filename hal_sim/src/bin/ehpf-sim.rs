//! `ehpf-sim`: run, compare, check, render and benchmark ehpf on the simulated robot.
//!
//! One clap-derived subcommand per command, each handled by one `fn` returning
//! `Result<ExitCode, Failure>`; `main` turns a [`Failure`] into exactly one line on stderr and
//! its exit status (DESIGN.md "Contracts": 0 goal reached / success, 3 not reached, 2 bad
//! input). Usage errors are folded to one line (with the names of missing arguments) and exit
//! 2 too; a panic, which no path should reach, prints one line and exits 3.
//!
//! Nothing is lost: every output path is checked ([`hal_sim::outfile::check`]) before any
//! work, two outputs naming one file are bad input, and every file is written atomically.
//! Ctrl-C during `run` ends the simulation where it is and writes the report so far with
//! status `interrupted` (exit 3); a second Ctrl-C quits at once.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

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
    /// Run EHPF in closed loop (the paper's single-obstacle case without a scenario).
    Run(RunArgs),
    /// Run EHPF and the whole-map baselines on one world, as a table.
    Compare(CompareArgs),
    /// The benchmark suite, with ratios against baselines measured in the same run.
    Bench(BenchArgs),
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    /// The scenario file (TOML); without it, the paper's single-obstacle case.
    #[arg(conflicts_with = "map")]
    scenario: Option<PathBuf>,
    /// Run on a map file alone (ROS YAML or MovingAI .map), with `--start` and `--goal`.
    #[arg(long, value_name = "FILE", requires_all = ["start", "goal"])]
    map: Option<PathBuf>,
    /// Metres per cell of a MovingAI `.map` given with `--map`.
    #[arg(long, value_name = "M", requires = "map", allow_negative_numbers = true)]
    map_resolution: Option<f32>,
    /// Start pose for `--map`: X,Y[,DEG] (metres, degrees).
    #[arg(long, value_name = "X,Y[,DEG]", requires = "map", allow_hyphen_values = true)]
    start: Option<String>,
    /// Goal for `--map`: X,Y (metres).
    #[arg(long, value_name = "X,Y", requires = "map", allow_hyphen_values = true)]
    goal: Option<String>,
    /// Write the JSON run report here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the SVG picture of the run here.
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// Simulated seconds each attempt may take, instead of the scenario's `run.max_time`.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    max_time: Option<f64>,
    /// Start from what an earlier run on this scenario learned (its best path and occupancy
    /// memory), kept by `--save-learned`.
    #[arg(long, value_name = "FILE")]
    load_learned: Option<PathBuf>,
    /// Keep what this run learned (its best path and occupancy memory) in FILE, for
    /// `--load-learned`; written only when an attempt reached the goal.
    #[arg(long, value_name = "FILE")]
    save_learned: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct CompareArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// Write the JSON compare report here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum BenchSuite {
    /// The numeric core: SOR against Gauss–Seidel on the local grid.
    Solver,
    /// Every scenario in the scenarios folder, closed loop, against the baselines.
    Scenarios,
    /// Seeded start/goal pairs from the real maps: EHPF, D* Lite, optimal, whole-map field.
    Maps,
}

#[derive(Debug, clap::Args)]
struct BenchArgs {
    /// Which suite (solver and scenarios without it; maps only when named).
    suite: Option<BenchSuite>,
    /// Folder of scenario files for the `scenarios` suite.
    #[arg(long, value_name = "DIR", default_value = "scenarios")]
    dir: PathBuf,
    /// Write the results as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// `maps`: a few pairs per map set (the CI sample) instead of the full benchmark.
    #[arg(long)]
    quick: bool,
    /// `maps`: the shared maps folder.
    #[arg(long, value_name = "DIR", default_value = hal_sim::bench_maps::DEFAULT_MAPS_DIR)]
    maps: PathBuf,
    /// `maps`: write one SVG per pair into this folder.
    #[arg(long, value_name = "DIR")]
    svg_dir: Option<PathBuf>,
    /// `maps`: pairs per map set (overrides the default of --quick or the full run).
    #[arg(long, value_name = "N", hide = true)]
    pairs: Option<usize>,
    /// `maps`: only these map sets, comma-separated.
    #[arg(long, value_name = "NAMES", value_delimiter = ',', hide = true)]
    sets: Option<Vec<String>>,
    /// `maps`: seed of the pair draws.
    #[arg(long, value_name = "SEED", hide = true)]
    seed: Option<u64>,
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
        Command::Run(args) => run(&args),
        Command::Compare(args) => compare(&args),
        Command::Bench(args) => bench(&args),
    };
    match result {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("{}", one_line(&failure.line));
            ExitCode::from(failure.status)
        }
    }
}

/// Help and version go to stdout with status 0; any other usage error is one line, status 2,
/// that keeps what clap lists after a colon (the missing arguments' names).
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
            eprintln!("ehpf-sim: {} (see ehpf-sim --help)", usage_line(&rendered));
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

/// clap's rendered usage error as one line: its first line, and when that ends in a colon
/// ("the following required arguments were not provided:") the indented lines that follow it,
/// comma-separated, before the blank line and the usage.
fn usage_line(rendered: &str) -> String {
    let mut lines = rendered.lines().map(str::trim).skip_while(|l| l.is_empty());
    let first = lines.next().unwrap_or("bad arguments");
    let first = first.strip_prefix("error: ").unwrap_or(first);
    if !first.ends_with(':') {
        return one_line(first);
    }
    let listed: Vec<&str> = lines.take_while(|l| !l.is_empty()).collect();
    one_line(&format!("{first} {}", listed.join(", ")))
}

/// Set by the first Ctrl-C: the run in progress stops and reports what it has.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Installs the Ctrl-C handler: the first press asks the run to stop (polled between control
/// cycles), a second quits at once with exit status 3.
fn catch_interrupt() {
    let installed = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            std::process::exit(i32::from(EXIT_NOT_REACHED));
        }
    });
    if let Err(e) = installed {
        log::warn!("Ctrl-C will not write a report: {e}");
    }
}

/// Checks every output path before any work: each writable, no two the same file.
fn check_outputs(outputs: &[(&str, Option<&PathBuf>)]) -> Result<(), Failure> {
    let given: Vec<(&str, &Path)> =
        outputs.iter().filter_map(|(flag, p)| p.map(|p| (*flag, p.as_path()))).collect();
    for (_, path) in &given {
        hal_sim::outfile::check(path).map_err(Failure::bad_input)?;
    }
    hal_sim::outfile::distinct(&given).map_err(Failure::bad_input)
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
    check_outputs(&[("--svg", Some(&args.svg))])?;
    let world = scenario.world()?;
    let svg = Picture::for_scenario(&world, &scenario).render();
    write_output(&args.svg, svg.as_bytes())?;
    println!("{}: wrote {}", args.scenario.display(), args.svg.display());
    Ok(ExitCode::SUCCESS)
}

/// `print!` that ignores a closed stdout (e.g. piped into `head`) instead of panicking.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

/// `println!` that ignores a closed stdout.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// The scenario `run` was asked for: a file, a map with start and goal, or the paper's case.
fn run_scenario(args: &RunArgs) -> Result<Scenario, Failure> {
    let mut scenario = if let Some(map) = &args.map {
        if let Some(r) = args.map_resolution.filter(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(Failure::bad_input(format_args!(
                "<command line>: --map-resolution: must be a number of metres above zero, got {r}"
            )));
        }
        let start = parse_numbers("--start", args.start.as_deref().unwrap_or(""), 2, 3)?;
        let goal = parse_numbers("--goal", args.goal.as_deref().unwrap_or(""), 2, 2)?;
        let heading = start.get(2).copied().unwrap_or(0.0).to_radians();
        let pose = firmware::Pose::new(start[0], start[1], heading);
        let goal = firmware::Vec2::new(goal[0], goal[1]);
        Scenario::on_map(map, args.map_resolution, pose, goal)?
    } else {
        match &args.scenario {
            Some(path) => Scenario::load(path)?,
            None => Scenario::paper_single_obstacle(),
        }
    };
    if let Some(t) = args.max_time {
        if !(t.is_finite() && t > 0.0 && t <= hal_sim::scenario::MAX_TIME_S) {
            return Err(Failure::bad_input(format_args!(
                "<command line>: --max-time: expected seconds above 0 and at most {}, got {t}",
                hal_sim::scenario::MAX_TIME_S
            )));
        }
        scenario.run.max_time_s = t as f32;
    }
    Ok(scenario)
}

/// `X,Y[,Z]`: between `min` and `max` finite numbers separated by commas.
fn parse_numbers(flag: &str, text: &str, min: usize, max: usize) -> Result<Vec<f32>, Failure> {
    let what = if max > min { "X,Y[,DEG]" } else { "X,Y" };
    let bad = || {
        Failure::bad_input(format_args!(
            "<command line>: {flag}: expected {what} as finite numbers, got {text:?}"
        ))
    };
    let values: Vec<f32> = text
        .split(',')
        .map(|v| v.trim().parse::<f32>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(bad)?;
    if values.len() < min || values.len() > max {
        return Err(bad());
    }
    Ok(values)
}

/// `run [SCENARIO.toml] [--json FILE] [--svg FILE]`: the closed loop, its summary, report
/// and picture; exit 0 when the final attempt reached the goal, 3 otherwise (an interrupted
/// run included: it writes what it has).
fn run(args: &RunArgs) -> Result<ExitCode, Failure> {
    let scenario = run_scenario(args)?;
    check_outputs(&[
        ("--json", args.json.as_ref()),
        ("--svg", args.svg.as_ref()),
        ("--save-learned", args.save_learned.as_ref()),
    ])?;
    let fingerprint = hal_sim::learned::fingerprint(&scenario);
    let load = args.load_learned.as_deref().map(|p| load_learned(p, fingerprint)).transpose()?;
    let world = scenario.world()?;
    let setup = hal_sim::sim::SimSetup::from_scenario(&scenario)
        .map_err(|e| Failure::bad_input(format_args!("{}: {e}", scenario.source)))?;
    catch_interrupt();
    let recorder = hal_sim::sim::Recorder::new();
    let stop = || INTERRUPTED.load(Ordering::SeqCst);
    let (output, learned) = hal_sim::sim::run_recorded_learning(
        &world,
        &setup,
        recorder,
        stop,
        load.as_ref(),
        fingerprint,
    )
    .map_err(|e| Failure::bad_input(format_args!("{}: {e}", scenario.source)))?;
    let report = output.report(&world);
    out!("{}", output.summary(&scenario.name, &report));
    if let Some(path) = &args.json {
        write_output(path, report.to_json().as_bytes())?;
        outln!("wrote {}", path.display());
    }
    if let Some(path) = &args.svg {
        let svg = output.picture(&world, &scenario, &report).render();
        write_output(path, svg.as_bytes())?;
        outln!("wrote {}", path.display());
    }
    if let Some(path) = &args.save_learned {
        match learned {
            Some(l) => {
                write_output(path, &l.encode())?;
                outln!(
                    "wrote {} (a best path of {} points and the memory)",
                    path.display(),
                    l.path.len()
                );
            }
            None => eprintln!(
                "ehpf-sim: no attempt reached the goal: nothing learned, {} left as it was",
                path.display()
            ),
        }
    }
    if output.summary.end == hal_sim::sim::AttemptEnd::Interrupted {
        eprintln!("ehpf-sim: interrupted; the report holds the run so far");
    }
    Ok(reached_code(report.metrics.reached))
}

/// Largest learned-state file read: the memory and a full path with room to spare.
const MAX_LEARNED_BYTES: u64 = 64 * 1024;

/// Reads the learned-state file at `path` for the scenario of `fingerprint`: a regular file
/// (a pipe is refused before it is opened), at most [`MAX_LEARNED_BYTES`], decoded whole.
fn load_learned(path: &Path, fingerprint: u64) -> Result<hal_sim::learned::LearnedState, Failure> {
    let bad = |why: &dyn std::fmt::Display| {
        Failure::bad_input(format_args!("{}: --load-learned: {why}", path.display()))
    };
    use hal_sim::infile::Refusal;
    let bytes = hal_sim::infile::read_bounded(path, MAX_LEARNED_BYTES).map_err(|r| match r {
        Refusal::Io(e) => bad(&e),
        Refusal::NotRegular { .. } => bad(&"not a regular file"),
        Refusal::TooLarge => {
            bad(&format_args!("a learned-state file is at most {MAX_LEARNED_BYTES} bytes"))
        }
    })?;
    hal_sim::learned::LearnedState::decode(&bytes, fingerprint).map_err(|e| bad(&e))
}

/// `compare SCENARIO.toml [--json FILE]`: EHPF against the baselines; exit as `run`.
fn compare(args: &CompareArgs) -> Result<ExitCode, Failure> {
    let scenario = Scenario::load(&args.scenario)?;
    check_outputs(&[("--json", args.json.as_ref())])?;
    let comparison = hal_sim::compare::compare(&scenario).map_err(Failure::bad_input)?;
    out!("{}", hal_sim::compare::compare_table(&scenario.name, &comparison));
    if let Some(path) = &args.json {
        write_output(path, comparison.report.to_json().as_bytes())?;
        outln!("wrote {}", path.display());
    }
    Ok(reached_code(comparison.report.run.metrics.reached))
}

/// `bench [solver|scenarios|maps] [--dir DIR] [--json FILE]`: the benchmark suites (`maps`
/// only when named: it runs for minutes).
///
/// With one suite named, the JSON file is that suite's array, one object per problem (the
/// contract `bench solver --json` keeps); with none, an object holding both arrays.
fn bench(args: &BenchArgs) -> Result<ExitCode, Failure> {
    if args.suite == Some(BenchSuite::Maps) {
        return bench_maps(args);
    }
    check_outputs(&[("--json", args.json.as_ref())])?;
    let mut json = serde_json::Map::new();
    if matches!(args.suite, None | Some(BenchSuite::Scenarios)) {
        let paths = hal_sim::scenario::files_in(&args.dir).map_err(|e| {
            Failure::bad_input(format_args!("{}: cannot read folder: {e}", args.dir.display()))
        })?;
        let mut rows = Vec::new();
        for path in &paths {
            let scenario = Scenario::load(path)?;
            rows.push(hal_sim::bench::bench_scenario(&scenario).map_err(Failure::bad_input)?);
        }
        out!("{}", hal_sim::bench::bench_table(&rows));
        json.insert("scenarios".into(), serde_json::to_value(&rows).unwrap_or_default());
    }
    if matches!(args.suite, None | Some(BenchSuite::Solver)) {
        let rows = hal_sim::bench::solver_suite();
        outln!(
            "\n{:<8} {:>7} {:>12} {:>11} {:>10} {:>12} {:>8} {:>10}",
            "grid",
            "sweeps",
            "ns/cell upd",
            "solve us",
            "GS sweeps",
            "GS us",
            "speedup",
            "residual"
        );
        for r in &rows {
            outln!(
                "{:<8} {:>7} {:>12.2} {:>11.1} {:>10} {:>12.1} {:>7.1}x {:>10.1e}{}",
                r.grid,
                r.sweeps,
                r.ns_per_cell_update,
                r.solve_us,
                r.gauss_seidel_sweeps,
                r.gauss_seidel_us,
                r.speedup,
                r.residual,
                if r.converged { "" } else { " (not converged)" }
            );
        }
        json.insert("solver".into(), serde_json::to_value(&rows).unwrap_or_default());
    }
    if let Some(path) = &args.json {
        let value = match args.suite {
            Some(BenchSuite::Solver) => json.remove("solver").unwrap_or_default(),
            Some(BenchSuite::Scenarios) => json.remove("scenarios").unwrap_or_default(),
            None | Some(BenchSuite::Maps) => serde_json::Value::Object(json),
        };
        let text = serde_json::to_string_pretty(&value).unwrap_or_default();
        write_output(path, text.as_bytes())?;
        outln!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `bench maps [--quick] [--json FILE] [--svg-dir DIR] [--maps DIR]`: the real-map pairs; the
/// output path is checked before the (long) run.
fn bench_maps(args: &BenchArgs) -> Result<ExitCode, Failure> {
    use hal_sim::bench_maps as maps;
    if let Some(path) = &args.json {
        maps::check_output_path(path).map_err(Failure::bad_input)?;
    }
    let mut cfg = maps::MapsBenchConfig::new(args.maps.clone(), args.quick);
    cfg.pairs_per_set = args.pairs.unwrap_or(cfg.pairs_per_set);
    cfg.seed = args.seed.unwrap_or(cfg.seed);
    cfg.sets.clone_from(&args.sets);
    cfg.svg_dir.clone_from(&args.svg_dir);
    let result = maps::run(&cfg).map_err(Failure::bad_input)?;
    out!("{}", maps::table(&result));
    if let Some(path) = &args.json {
        write_output(path, result.to_json().as_bytes())?;
        outln!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// 0 when the goal was reached, 3 when not.
fn reached_code(reached: bool) -> ExitCode {
    if reached { ExitCode::SUCCESS } else { ExitCode::from(EXIT_NOT_REACHED) }
}

/// Writes an output file atomically; a path that cannot be written is bad input naming the
/// file.
fn write_output(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    hal_sim::outfile::write_atomic(path, bytes).map_err(Failure::bad_input)
}

/// `text` folded onto one line.
fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}
