//! `omni-sim run [SCENARIO] [--out DIR] [--mcap]`: runs a scenario (or the built-in demo),
//! prints the summary table, and writes `log.csv`, `summary.json`, figures and the replay
//! `report.html` to DIR (with `--mcap`, also `run.mcap` for Foxglove).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use omni_sim::Scenario;

#[derive(Parser)]
#[command(name = "omni-sim", version, about = "Simulate an omnidirectional robot running the omni-core controller")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scenario (TOML); without one, the built-in demo.
    Run {
        /// Scenario file.
        scenario: Option<PathBuf>,
        /// Output directory for log.csv, summary.json, the figures and report.html.
        #[arg(long, default_value = "omni-sim-out")]
        out: PathBuf,
        /// Also write the run as run.mcap (Foxglove's JSON schemas) to the output directory.
        #[arg(long)]
        mcap: bool,
    },
    /// Print the built-in demo scenario as TOML (a template for your own).
    Demo,
}

fn main() -> ExitCode {
    // `omni-sim run --help` ends with the tables of log columns, summary keys and fault bits.
    let command = Cli::command().mut_subcommand("run", |c| c.after_long_help(omni_sim::tables::help_text()));
    let cli = Cli::from_arg_matches(&command.get_matches()).unwrap_or_else(|e| e.exit());
    match cli.command {
        Cmd::Demo => match toml::to_string(&Scenario::demo()) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => fail(&e.to_string()),
        },
        Cmd::Run { scenario, out, mcap } => {
            let s = match &scenario {
                Some(p) => match Scenario::load(p) {
                    Ok(s) => s,
                    Err(e) => return fail(&e.to_string()),
                },
                None => Scenario::demo(),
            };
            let bar = ProgressBar::new(1000);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {percent:>3}% simulated, {elapsed} elapsed")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            let started = Instant::now();
            let result = omni_sim::run(&s, &mut |f| bar.set_position((f * 1000.0) as u64));
            bar.finish_and_clear();
            let mut result = match result {
                Ok(r) => r,
                Err(e) => return fail(&e.to_string()),
            };
            result.summary.sim_seconds_per_wall_second =
                Some(result.summary.duration_s / started.elapsed().as_secs_f64().max(1e-9));
            print!("{}", result.summary.table());
            if let Err(e) = write_outputs(&result, &out) {
                return fail(&e);
            }
            if let Err(e) = omni_sim::report::write_run_html(&out.join("report.html"), &s, &result) {
                return fail(&e);
            }
            if mcap && let Err(e) = omni_sim::mcap_export::write_run_mcap(&out.join("run.mcap"), &s, &result) {
                return fail(&e);
            }
            println!("wrote {}/log.csv, summary.json, path.svg, wheels.svg, slip.svg, forces.svg", out.display());
            println!("replay: {}{}", out.join("report.html").display(), if mcap { ", Foxglove: run.mcap" } else { "" });
            ExitCode::SUCCESS
        }
    }
}

fn write_outputs(result: &omni_sim::RunResult, out: &std::path::Path) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    result.log.write_csv(&out.join("log.csv")).map_err(|e| e.to_string())?;
    let json = serde_json::to_string_pretty(&result.summary).map_err(|e| e.to_string())?;
    std::fs::write(out.join("summary.json"), json + "\n").map_err(|e| e.to_string())?;
    omni_sim::figures::run_figures(&result.log, out)
}

fn fail(msg: &str) -> ExitCode {
    eprintln!("omni-sim: {msg}");
    ExitCode::FAILURE
}
