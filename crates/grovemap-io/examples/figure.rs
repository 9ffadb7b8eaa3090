//! Renders an example figure like the paper's Fig. 10: a worker-density map over a small grove,
//! with trees, the robot's path, contours, and a zoomed view, plus the standard outputs.
//!
//! `cargo run -p grovemap-io --example figure -- OUT_DIR` (default `out/figure`).

use std::path::PathBuf;

use grovemap::kde::GridSpec;
use grovemap::{
    Bandwidth, BandwidthChoice, ObjectMap, Observation, ObservationStore, Point2, Rect,
};
use grovemap_io::{
    Colormap, ContourLevels, PlotOptions, SpeedMaskParams, collision_probability_grid,
    render_heatmap, write_grid_csv, write_grid_npy, write_nav2_speed_mask,
};

/// A small deterministic jitter in `[-0.5, 0.5)` from an index (SplitMix64 finaliser).
fn jitter(k: u64) -> f64 {
    let mut z = k.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out: PathBuf = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("out/figure"), PathBuf::from);
    std::fs::create_dir_all(&out)?;

    // A grove of 4 rows 6 m apart, trees every 4 m (the paper's Fig. 2 spacing).
    let trees: Vec<Point2> = (0..4)
        .flat_map(|r| (0..9).map(move |t| Point2::new(4.0 * t as f64, 6.0 * r as f64)))
        .collect();
    // Workers walk the alley between rows 1 and 2 and stop at two trees; a weed patch sits
    // in the first alley.
    let mut obs = Vec::new();
    let mut k = 0u64;
    let mut push = |x: f64, y: f64, spread: f64, obs: &mut Vec<Observation>| {
        k += 2;
        obs.push(Observation::new(
            x + spread * jitter(k),
            y + spread * jitter(k + 1),
            0.0,
        ));
    };
    for s in 0..3000 {
        let x = 32.0 * (s as f64 / 3000.0);
        push(x, 9.0 + 0.6 * (x / 5.0).sin(), 1.0, &mut obs);
    }
    for s in 0..1500 {
        let (cx, cy) = if s % 2 == 0 {
            (12.0, 7.2)
        } else {
            (24.0, 10.6)
        };
        push(cx, cy, 1.2, &mut obs);
    }
    for _ in 0..800 {
        push(18.5, 3.0, 1.6, &mut obs);
    }
    let store = ObservationStore::builder().quota(2000).seed(7).build()?;
    let mut map = ObjectMap::new(store, BandwidthChoice::Fixed(Bandwidth::isotropic(0.5)?));
    map.insert_batch(&obs);
    let kde = map.kde()?;
    let origin = Point2::new(-2.0, -2.0);
    let grid = kde.density_grid(&GridSpec::new(origin, 0.1, 360, 220)?)?;

    // The robot's lawn-mower path along the alleys.
    let mut trajectory = Vec::new();
    for (r, y) in [3.0, 9.0, 15.0].iter().enumerate() {
        let (a, b) = if r % 2 == 0 {
            (-1.0, 33.0)
        } else {
            (33.0, -1.0)
        };
        trajectory.push(Point2::new(a, *y + 0.15 * jitter(100 + r as u64)));
        trajectory.push(Point2::new(b, *y));
    }

    let mut options = PlotOptions {
        title: "Worker presence density (quota 2000 observations)".to_owned(),
        colormap: Colormap::WhiteRed,
        trees: trees.clone(),
        trajectory,
        contours: Some(ContourLevels::FractionsOfMax(vec![0.25, 0.5, 0.75])),
        ..PlotOptions::default()
    };
    render_heatmap(&out.join("map.png"), &grid, &options)?;
    options.title = "Zoom: the worker stop at (12, 7)".to_owned();
    options.zoom = Rect::new(Point2::new(8.0, 4.0), Point2::new(17.0, 11.0));
    options.smooth = true;
    render_heatmap(&out.join("zoom.png"), &grid, &options)?;
    options.zoom = None;
    options.smooth = false;
    options.colormap = Colormap::Viridis;
    options.title = "Worker presence density (viridis)".to_owned();
    render_heatmap(&out.join("map-viridis.png"), &grid, &options)?;
    // A narrow, tall window at a small size: the text scales with the width.
    options.title = "One alley, 600 px".to_owned();
    options.zoom = Rect::new(Point2::new(10.0, -1.0), Point2::new(14.0, 13.0));
    options.width_px = 600;
    render_heatmap(&out.join("alley-small.png"), &grid, &options)?;

    write_grid_csv(&out.join("density.csv"), &grid)?;
    write_grid_npy(&out.join("density.npy"), &grid)?;
    let p = collision_probability_grid(&grid, 0.8)?;
    write_nav2_speed_mask(
        &out,
        "speed_mask",
        &p,
        SpeedMaskParams {
            k: 3.0,
            p_min: 0.01,
            unknown_percent: None,
        },
    )?;
    println!("wrote {}", out.display());
    Ok(())
}
