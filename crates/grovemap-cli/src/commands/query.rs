//! `grovemap query`: densities and area probabilities over a CSV of points.

use anyhow::{Context as _, Result};
use grovemap::{Accuracy, ObjectMap};
use grovemap_io::read_points_csv;

use crate::cli::QueryArgs;
use crate::parse;

pub fn run(a: &QueryArgs) -> Result<()> {
    anyhow::ensure!(a.period > 0, "--period must be at least 1");
    let obs = read_points_csv(&a.points)?;
    anyhow::ensure!(!obs.is_empty(), "{}: no points", a.points.display());
    let accuracy = Accuracy::relative_to_peak(a.accuracy).context("--accuracy")?;
    let bandwidth = parse::bandwidth(&a.bandwidth)?;
    let mut queries =
        a.at.iter()
            .map(|s| parse::point(s))
            .collect::<Result<Vec<_>>>()?;
    if let Some(q) = &a.queries {
        queries.extend(read_points_csv(q)?.into_iter().map(|o| o.position));
    }
    let rects = a
        .rect
        .iter()
        .map(|s| parse::rect(s))
        .collect::<Result<Vec<_>>>()?;

    // Cell size from the bandwidth when fixed; the default otherwise.
    let cell_m = match bandwidth {
        grovemap::BandwidthChoice::Fixed(b) => (accuracy.radius() * b.hx().max(b.hy())).max(1e-3),
        grovemap::BandwidthChoice::Rule(_) => grovemap::store::DEFAULT_CELL_M,
    };
    let mut map =
        ObjectMap::new(parse::store(&a.store, cell_m)?, bandwidth).with_accuracy(accuracy);
    for chunk in obs.chunks(a.period) {
        map.insert_batch(chunk);
    }
    let kde = map.kde().context("choosing the bandwidth")?;
    let s = map.store();
    eprintln!(
        "{} points read, {} stored (p = {:.4e}); bandwidth hx = {:.4} m, hy = {:.4} m",
        obs.len(),
        s.len(),
        s.p(),
        kde.bandwidth().hx(),
        kde.bandwidth().hy()
    );
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    if !queries.is_empty() {
        writeln!(out, "x,y,density_per_m2")?;
        for (q, f) in queries.iter().zip(kde.density_many(&queries)?) {
            writeln!(out, "{},{},{:.9e}", q.x, q.y, f)?;
        }
    }
    if !rects.is_empty() {
        writeln!(out, "x0,y0,x1,y1,probability")?;
        for r in &rects {
            writeln!(
                out,
                "{},{},{},{},{:.9e}",
                r.min().x,
                r.min().y,
                r.max().x,
                r.max().y,
                kde.probability_in(r)
            )?;
        }
    }
    Ok(())
}
