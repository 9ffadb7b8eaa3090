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

/// Loads a map file, and when the file is not one but a log `grovemap map` reads (a ROS 2 bag,
/// a CARMEN log, a scans CSV, pedestrians), says how to make a map of it.
pub fn load_map(path: &std::path::Path) -> anyhow::Result<grovemap::ObjectMap> {
    load_map_and_skipped(path).map(|(map, _)| map)
}

/// [`load_map`], and the tags of the sections it skipped (see
/// [`grovemap_io::load_map_and_skipped`]).
pub fn load_map_and_skipped(
    path: &std::path::Path,
) -> anyhow::Result<(grovemap::ObjectMap, Vec<String>)> {
    match grovemap_io::load_map_and_skipped(path) {
        Err(e @ grovemap_io::Error::NotAMapFile { .. }) => {
            use grovemap_io::LogFormat as F;
            let p = path.display();
            let hint = match grovemap_io::sniff_format(path) {
                Ok(F::ScanCsv) => format!(
                    "; for a CSV: `grovemap map --input {p} --out MAP.grovemap` makes a map of a scans CSV, `grovemap query --points {p}` queries a CSV of points"
                ),
                Ok(f) => format!(
                    "; it reads as {}: make a map of it with `grovemap map --input {p} --out MAP.grovemap`",
                    f.description()
                ),
                Err(_) => String::new(),
            };
            Err(anyhow::anyhow!("{e}{hint}"))
        }
        other => Ok(other?),
    }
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

/// A number for a message: as written for ordinary magnitudes, in exponent form for huge or
/// tiny ones (`1e300` rather than 301 digits).
pub(crate) fn show(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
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

/// Checks, before any work, that `path` (the value of `flag`) can be a file to write: not a
/// directory, and in a directory that exists. (Whether it may be written is known only when
/// it is: a save fails then, leaving any old file as it was.)
pub(crate) fn check_output_file(flag: &str, path: &std::path::Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        !path.is_dir(),
        "{flag} {}: is a directory (name a file in it)",
        path.display()
    );
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        anyhow::ensure!(
            parent.is_dir(),
            "{flag} {}: the directory {} does not exist",
            path.display(),
            parent.display()
        );
    }
    Ok(())
}

/// Creates the output directory `--out` names (and its parents), or says plainly that it is
/// a file (the operating system's "File exists" names neither). Keep the returned guard for
/// the whole command: a directory it created that is still empty when the guard drops (the
/// command failed before writing anything) is removed again, so a failed run leaves nothing.
pub(crate) fn create_out_dir(out: &std::path::Path) -> anyhow::Result<OutDir> {
    if out.exists() && !out.is_dir() {
        anyhow::bail!(
            "--out {}: is a file, not a directory (the outputs go into a directory)",
            out.display()
        );
    }
    let created = !out.exists();
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("creating --out {}: {e}", out.display()))?;
    Ok(OutDir {
        path: created.then(|| out.to_path_buf()),
    })
}

/// The output directory of a command (see [`create_out_dir`]).
#[must_use = "the directory is removed again when this drops while it is empty"]
#[derive(Debug)]
pub(crate) struct OutDir {
    /// The directory, when this run created it.
    path: Option<std::path::PathBuf>,
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if let Some(path) = &self.path {
            let empty = std::fs::read_dir(path).is_ok_and(|mut d| d.next().is_none());
            if empty {
                // Best effort: a directory someone else filled meanwhile is not empty, and
                // remove_dir never removes a non-empty one.
                let _ = std::fs::remove_dir(path);
            }
        }
    }
}
