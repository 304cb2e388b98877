//! `ehpf-sim`: run, compare, check, render and benchmark ehpf on the simulated robot.

fn main() {
    eprintln!("ehpf-sim: no subcommands yet");
    std::process::exit(2);
}
