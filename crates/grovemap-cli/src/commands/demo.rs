//! `grovemap demo`: a synthetic orchard stream through a bounded store, a map and a picture.
//!
//! The stream stands in for the simulator (a later issue replaces it): a grove of 9 rows of
//! 14 trees, 6 m between rows and 4 m between trees (about 3000 m^2, the paper's grove), with
//! weed patches around a third of the trees, denser in one corner, and a worker walking the
//! corridor between rows 3 and 4. Each period offers `per_period` hits drawn from that mixture.

use std::time::Instant;

use anyhow::{Context as _, Result};
use grovemap::kde::GridSpec;
use grovemap::{Grove, GroveLayout, ObjectMap, Observation, Point2, Rect, RegularGrove, Tag};
use grovemap_io::{
    Colormap, ContourLevels, PlotOptions, render_heatmap, save_map, write_observations_csv,
};
use rand::{RngExt as _, SeedableRng as _};
use rand_distr::{Distribution as _, Normal};

use super::human_bytes;
use crate::cli::DemoArgs;
use crate::console::outln;
use crate::parse;

/// The most cells the density picture may have (`--resolution`), 4096^2.
const MAX_CELLS: usize = 16_777_216;

/// The store's acceptance probability `p` for people: plain decimals down to 1e-4, then
/// scientific notation (tiny values stay visible), and a word on 0 (the product
/// `p (C/N)^alpha` has gone below the smallest double, as a very large alpha makes it).
pub(crate) fn format_p(p: f64) -> String {
    if p == 0.0 {
        "0 (below the smallest double: the store takes in no new observation)".to_owned()
    } else if p >= 1e-4 {
        format!("{p:.6}")
    } else {
        format!("{p:.4e}")
    }
}

const ROWS: usize = 9;
const TREES: usize = 14;
const ROW_SPACING_M: f64 = 6.0;
const TREE_SPACING_M: f64 = 4.0;

/// Tag of weed hits.
const WEED: Tag = Tag(1);
/// Tag of worker hits.
const WORKER: Tag = Tag(2);

struct Orchard {
    patches: Vec<(Point2, f64, f64)>, // centre, sd (m), weight
    total_weight: f64,
    worker_x_m: f64,
}

impl Orchard {
    fn new(rng: &mut rand::rngs::Xoshiro256PlusPlus) -> Self {
        let mut patches = Vec::new();
        for r in 0..ROWS {
            for t in 0..TREES {
                if rng.random_range(0.0..1.0) < 1.0 / 3.0 {
                    let tree = Point2::new(r as f64 * ROW_SPACING_M, t as f64 * TREE_SPACING_M);
                    let off = Point2::new(rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5));
                    // Denser weeds towards the low corner (an irrigation leak, say).
                    let weight = 1.0 + 4.0 * (-(tree.coords.norm() / 20.0)).exp();
                    patches.push((
                        Point2::new(tree.x + off.x, tree.y + off.y),
                        rng.random_range(0.3..0.8),
                        weight,
                    ));
                }
            }
        }
        let total_weight = patches.iter().map(|p| p.2).sum();
        Self {
            patches,
            total_weight,
            worker_x_m: 3.5 * ROW_SPACING_M,
        }
    }

    fn sample(
        &self,
        rng: &mut rand::rngs::Xoshiro256PlusPlus,
        unit: &Normal<f64>,
        t: f64,
    ) -> Observation {
        if rng.random_range(0.0..1.0) < 0.25 {
            let y = rng.random_range(0.0..(TREES - 1) as f64 * TREE_SPACING_M);
            let x = self.worker_x_m + 0.3 * unit.sample(rng);
            return Observation::new(x, y, t).with_tag(WORKER);
        }
        let mut u = rng.random_range(0.0..self.total_weight);
        let mut chosen = &self.patches[0];
        for p in &self.patches {
            if u < p.2 {
                chosen = p;
                break;
            }
            u -= p.2;
        }
        let (c, sd, _) = *chosen;
        Observation::new(c.x + sd * unit.sample(rng), c.y + sd * unit.sample(rng), t).with_tag(WEED)
    }
}

pub fn run(a: &DemoArgs) -> Result<()> {
    anyhow::ensure!(a.per_period > 0, "--per-period must be at least 1");
    anyhow::ensure!(
        a.observations > 0,
        "--observations must be at least 1 (a map of no observations has no density)"
    );
    let bandwidth = parse::bandwidth(&a.bandwidth)?;
    let store = parse::store(&a.store, 2.0)?;
    // The picture's grid, checked before the stream (clap has checked --resolution > 0).
    let margin = 3.0;
    let origin = Point2::new(-margin, -margin);
    let width = (((ROWS - 1) as f64 * ROW_SPACING_M + 2.0 * margin) / a.resolution).ceil();
    let height = (((TREES - 1) as f64 * TREE_SPACING_M + 2.0 * margin) / a.resolution).ceil();
    anyhow::ensure!(
        a.resolution.is_finite() && a.resolution > 0.0 && width * height <= MAX_CELLS as f64,
        "--resolution {} m: the picture would have {width:.0} x {height:.0} cells, more than {MAX_CELLS}; use a coarser resolution",
        a.resolution
    );
    let (width, height) = (width as usize, height as usize);
    let spec = GridSpec::new(origin, a.resolution, width, height).context("--resolution")?;
    let grove = RegularGrove::new(GroveLayout {
        row_spacing_m: ROW_SPACING_M,
        tree_spacing_m: TREE_SPACING_M,
        trunk_radius_m: 0.15,
        ..GroveLayout::paper(ROWS as u32, TREES as u32)
    })?;
    let mut map = ObjectMap::new(store, bandwidth).with_grove(Grove::Regular(grove));
    let _out_dir = crate::commands::create_out_dir(&a.out)?;

    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(a.store.seed ^ 0x5eed);
    let unit = Normal::new(0.0, 1.0).context("normal distribution")?;
    let orchard = Orchard::new(&mut rng);
    let periods = a.observations.div_ceil(a.per_period as u64);
    let bar = super::progress_bar(
        a.observations,
        "{spinner} streaming [{bar:30}] {human_pos}/{human_len} observations ({rate}, {eta})",
    )?;
    let bar = crate::console::with_rate(bar);
    let started = Instant::now();
    let mut batch = Vec::with_capacity(a.per_period);
    let mut offered = 0u64;
    for period in 0..periods {
        let n = (a.observations - offered).min(a.per_period as u64) as usize;
        let t = period as f64 * 0.1;
        batch.clear();
        batch.extend((0..n).map(|_| orchard.sample(&mut rng, &unit, t)));
        map.insert_batch(&batch);
        offered += n as u64;
        if period % 1024 == 0 {
            bar.set_position(offered);
        }
    }
    bar.finish_and_clear();
    let ingest = started.elapsed();

    let store = map.store();
    let kde = map.kde()?;
    outln!(
        "offered {} observations in {:.2} s ({:.1} M/s); stored {} (quota {}), p = {}",
        store.offered(),
        ingest.as_secs_f64(),
        store.offered() as f64 / ingest.as_secs_f64().max(1e-9) / 1e6,
        store.len(),
        store.quota().map_or("none".to_owned(), |c| c.to_string()),
        format_p(store.p())
    );
    outln!(
        "memory: {} ({:.1} bytes per stored observation, index included)",
        human_bytes(store.memory_bytes()),
        store.memory_bytes() as f64 / store.len().max(1) as f64
    );
    let bw = kde.bandwidth();
    outln!("bandwidth: hx = {:.3} m, hy = {:.3} m", bw.hx(), bw.hy());
    let heaviest = orchard
        .patches
        .iter()
        .max_by(|a, b| a.2.total_cmp(&b.2))
        .map(|p| p.0)
        .unwrap_or(Point2::origin());
    for (name, p) in [
        ("densest weed patch", heaviest),
        ("worker corridor", Point2::new(orchard.worker_x_m, 26.0)),
        ("open ground", Point2::new(1.5 * ROW_SPACING_M + 2.9, 2.0)),
    ] {
        outln!(
            "density at {name} ({:.1}, {:.1}): {:.4} per m^2",
            p.x,
            p.y,
            kde.density(p)?
        );
    }
    let ahead = Rect::around(Point2::new(orchard.worker_x_m, 26.0), 1.0, 1.0)
        .context("rectangle around the corridor")?;
    outln!(
        "probability of an object in the 2 m x 2 m square on the corridor: {:.4}",
        kde.probability_in(&ahead)
    );

    let map_path = a.out.join("map.grovemap");
    save_map(&map_path, &map.clone().with_grid(spec))?;
    let csv = a.out.join("stored.csv");
    write_observations_csv(&csv, store.iter())?;
    let grid = kde.density_grid(&spec)?;
    let png = a.out.join("density.png");
    let trees = (0..ROWS)
        .flat_map(|r| {
            (0..TREES)
                .map(move |t| Point2::new(r as f64 * ROW_SPACING_M, t as f64 * TREE_SPACING_M))
        })
        .collect();
    let options = PlotOptions {
        title: format!(
            "Object density, {} of {} hits kept",
            store.len(),
            store.offered()
        ),
        colormap: Colormap::WhiteRed,
        trees,
        contours: Some(ContourLevels::FractionsOfMax(vec![0.25, 0.5, 0.75])),
        ..PlotOptions::default()
    };
    render_heatmap(&png, &grid, &options)?;
    outln!(
        "wrote {} (the map), {} (the stored points) and {} (density on {width} x {height} cells of {} m, peak {:.3} per m^2)",
        map_path.display(),
        csv.display(),
        png.display(),
        a.resolution,
        grid.max()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn p_is_readable_from_one_to_underflow() {
        assert_eq!(super::format_p(1.0), "1.000000");
        assert_eq!(super::format_p(0.050369), "0.050369");
        assert_eq!(super::format_p(1.5e-200), "1.5000e-200");
        assert!(super::format_p(0.0).starts_with("0 (below the smallest double"));
    }
}
