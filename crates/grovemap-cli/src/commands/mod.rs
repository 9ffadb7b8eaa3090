//! One module per subcommand; each turns its arguments into library calls and files.

mod bench_peer;
mod demo;
mod export;
mod grid;
mod info;
mod map;
mod query;
mod render;
mod simulate;
mod slam;
mod soak;

use std::process::ExitCode;

use crate::cli::{Cli, Command};

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Demo(a) => demo::run(&a),
        Command::Info(a) => info::run(&a),
        Command::Render(a) => render::run(&a),
        Command::Export(a) => export::run(&a),
        Command::Query(a) => query::run(&a),
        Command::Map(a) => map::run(&a),
        Command::Soak(a) => soak::run(&a),
        Command::Slam(a) => slam::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::BenchPeer(a) => bench_peer::run(&a),
    }?;
    Ok(ExitCode::SUCCESS)
}

/// The store's inclusion probability for people: `p = ...` (the paper's `p`), or under the
/// half-life policy, where `p` stays 1, the probability that the newest observation is kept
/// (the weight the effort and presence layers use).
pub fn p_text(s: &grovemap::ObservationStore) -> String {
    match s.policy() {
        grovemap::Policy::HalfLife { .. } => {
            let t = s.newest_time().unwrap_or(0.0);
            format!(
                "p of the newest = {:.4e} (half-life policy)",
                s.inclusion_probability(t)
            )
        }
        _ => format!("p = {:.4e}", s.p()),
    }
}

/// Formats a byte count for people.
pub fn human_bytes(b: usize) -> String {
    let b = b as f64;
    if b >= 1024.0 * 1024.0 * 1024.0 {
        format!("{:.2} GiB", b / (1024.0 * 1024.0 * 1024.0))
    } else if b >= 1024.0 * 1024.0 {
        format!("{:.2} MiB", b / (1024.0 * 1024.0))
    } else if b >= 1024.0 {
        format!("{:.1} KiB", b / 1024.0)
    } else {
        format!("{b} B")
    }
}

/// A progress bar of `len` steps drawn with `template` (indicatif's syntax) and the project's
/// `=> ` bar characters.
pub fn progress_bar(len: u64, template: &str) -> anyhow::Result<indicatif::ProgressBar> {
    use anyhow::Context as _;
    let style = indicatif::ProgressStyle::with_template(template)
        .context("progress template")?
        .progress_chars("=> ");
    Ok(indicatif::ProgressBar::new(len).with_style(style))
}
