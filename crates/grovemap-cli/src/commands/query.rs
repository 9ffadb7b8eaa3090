//! `grovemap query`: densities and area probabilities over a map file or a CSV of points.

use anyhow::{Context as _, Result};
use grovemap::effort::Layer;
use grovemap::{Accuracy, BandwidthChoice, BandwidthRule, ObjectMap};
use grovemap_io::read_points_csv;

use crate::cli::QueryArgs;
use crate::parse;

/// The map to query: loaded from `--map`, or built from `--points` with the store settings.
fn map(a: &QueryArgs) -> Result<ObjectMap> {
    let bandwidth = a.bandwidth.as_deref().map(parse::bandwidth).transpose()?;
    let accuracy = a
        .accuracy
        .map(Accuracy::relative_to_peak)
        .transpose()
        .context("--accuracy")?;
    if let Some(path) = a.map.as_ref().or(a.map_file.as_ref()) {
        let mut map = super::load_map(path)?;
        if let Some(b) = bandwidth {
            map = map.with_bandwidth(b);
        }
        if let Some(acc) = accuracy {
            map = map.with_accuracy(acc);
        }
        let s = map.store();
        eprintln!(
            "{}: {} stored of {} offered ({})",
            path.display(),
            s.len(),
            s.offered(),
            super::p_text(s)
        );
        return Ok(map);
    }
    // Clap requires exactly one of --points and --map.
    let points = a.points.as_ref().context("--points or --map is required")?;
    anyhow::ensure!(a.period > 0, "--period must be at least 1");
    let obs = read_points_csv(points)?;
    anyhow::ensure!(!obs.is_empty(), "{}: no points", points.display());
    let bandwidth = bandwidth.unwrap_or(BandwidthChoice::Rule(BandwidthRule::Scott));
    let accuracy = accuracy.unwrap_or_default();
    // Cell size from the bandwidth when fixed; the default otherwise.
    let cell_m = match bandwidth {
        BandwidthChoice::Fixed(b) => (accuracy.radius() * b.hx().max(b.hy())).max(1e-3),
        BandwidthChoice::Rule(_) => grovemap::store::DEFAULT_CELL_M,
    };
    let mut map =
        ObjectMap::new(parse::store(&a.store, cell_m)?, bandwidth).with_accuracy(accuracy);
    let (mut rejected, mut first) = (0usize, None);
    for (k, chunk) in obs.chunks(a.period).enumerate() {
        let r = map.insert_batch(chunk);
        rejected += r.invalid;
        if first.is_none()
            && let Some(e) = r.errors.first()
        {
            first = Some((k * a.period + e.index, e.error.to_string()));
        }
    }
    // Points beyond the store's frame (100 km, 1e9 s from the first point): said, and an
    // error when they are most of the file (the map would be the first point alone).
    if let Some((i, why)) = first {
        let o = map.store().origin().unwrap_or(grovemap::Point2::origin());
        eprintln!(
            "warning: {}: the store rejected {rejected} of {} points, the first the file's point {} ({why}); its frame is fixed by the first point, at ({:.1}, {:.1}) m: an outlier there puts the rest out of its range",
            points.display(),
            obs.len(),
            i + 1,
            o.x,
            o.y
        );
        anyhow::ensure!(
            rejected * 2 <= obs.len(),
            "{}: the store rejected {rejected} of {} points (see the warning above)",
            points.display(),
            obs.len()
        );
    }
    let s = map.store();
    eprintln!(
        "{} points read, {} stored ({})",
        obs.len(),
        s.len(),
        super::p_text(s)
    );
    Ok(map)
}

pub fn run(a: &QueryArgs) -> Result<()> {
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
    let (layer, params) = parse::layer(&a.layer)?;
    let map = map(a)?;
    let source = a
        .points
        .as_ref()
        .or(a.map.as_ref())
        .or(a.map_file.as_ref())
        .map_or_else(String::new, |p| format!("{}: ", p.display()));
    let kde = map.kde().with_context(|| {
        format!("{source}choosing the bandwidth (give one with --bandwidth HX,HY)")
    })?;
    eprintln!(
        "bandwidth hx = {:.4} m, hy = {:.4} m",
        kde.bandwidth().hx(),
        kde.bandwidth().hy()
    );
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    if !queries.is_empty() && layer != Layer::Hits {
        let pm = map
            .presence(params)
            .with_context(|| format!("--layer {}", layer.name()))?;
        // One column per value: the layer (unless it is the confidence itself), then the
        // confidence; what the columns mean goes to stderr with the other notes.
        if layer == Layer::Confidence {
            writeln!(out, "x,y,confidence")?;
            eprintln!("confidence: kernel-weighted count of stored hits and looks");
        } else {
            writeln!(out, "x,y,{},confidence", layer.name())?;
            eprintln!(
                "{}: {}{}; confidence: kernel-weighted count of stored hits and looks",
                layer.name(),
                layer.unit(),
                if layer == Layer::Presence {
                    format!(
                        ", 'unknown' where the confidence is below --min-looks {}",
                        params.min_looks()
                    )
                } else {
                    String::new()
                }
            );
        }
        for (q, e) in queries.iter().zip(pm.at_many(&queries)?) {
            let value = match e.layer(layer) {
                Some(v) => format!("{v:.9e}"),
                None => "unknown".to_owned(),
            };
            if layer == Layer::Confidence {
                writeln!(out, "{},{},{:.3}", coord(q.x), coord(q.y), e.confidence)?;
            } else {
                let (x, y) = (coord(q.x), coord(q.y));
                writeln!(out, "{x},{y},{value},{:.3}", e.confidence)?;
            }
        }
    } else if !queries.is_empty() {
        writeln!(out, "x,y,density_per_m2")?;
        for (q, f) in queries.iter().zip(kde.density_many(&queries)?) {
            writeln!(out, "{},{},{:.9e}", coord(q.x), coord(q.y), f)?;
        }
    }
    if !rects.is_empty() {
        writeln!(out, "x0,y0,x1,y1,probability")?;
        for r in &rects {
            writeln!(
                out,
                "{},{},{},{},{:.9e}",
                coord(r.min().x),
                coord(r.min().y),
                coord(r.max().x),
                coord(r.max().y),
                kde.probability_in(r)
            )?;
        }
    }
    Ok(())
}

/// A query coordinate echoed in the CSV: its shortest exact decimal, in exponent form beyond
/// 1e15 m or below 1e-4 m (`1e300`, not 301 digits; a UTM northing keeps its digits).
pub(crate) fn coord(v: f64) -> String {
    if v == 0.0 || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::coord;

    #[test]
    fn coordinates_echo_exactly_and_briefly() {
        for (v, s) in [
            (10.0, "10"),
            (-0.25, "-0.25"),
            (5_123_456.789, "5123456.789"),
            (1e300, "1e300"),
            (-1e-9, "-1e-9"),
            (0.0, "0"),
        ] {
            assert_eq!(coord(v), s);
            assert_eq!(coord(v).parse::<f64>(), Ok(v));
        }
    }
}
