//! `grovemap info`: what a map file holds.

use std::collections::BTreeMap;

use anyhow::{Context as _, Result};
use grovemap::{BandwidthChoice, Grove, NearestTree as _, Policy};
use grovemap_io::MAP_FORMAT_VERSION;

use super::human_bytes;
use crate::cli::InfoArgs;
use crate::console::outln;

pub fn run(a: &InfoArgs) -> Result<()> {
    let map = super::load_map(&a.map)?;
    let bytes = std::fs::metadata(&a.map)
        .with_context(|| format!("reading {}", a.map.display()))?
        .len();
    let s = map.store();
    outln!(
        "map file: {} ({} bytes, format version {MAP_FORMAT_VERSION})",
        a.map.display(),
        bytes
    );
    match s.quota() {
        Some(c) => outln!("stored: {} observations (quota {c})", s.len()),
        None => outln!("stored: {} observations (no quota)", s.len()),
    }
    outln!("policy: {}", s.policy());
    match (s.policy(), s.key_threshold(), s.time_origin()) {
        (Policy::HalfLife { .. }, Some(k), Some(t0)) => {
            let lambda = s.policy().decay_rate().unwrap_or(f64::NAN);
            // A key beats the threshold with probability 1/2 at t = t0 + (k + ln ln 2) / lambda.
            let t_half = t0 + (k + std::f64::consts::LN_2.ln()) / lambda;
            outln!(
                "key threshold: {k:.4} (lambda = {lambda:.6e} 1/s): a new observation stamped {t_half:.3} s would be kept with probability 1/2"
            );
        }
        (Policy::HalfLife { .. }, _, _) => outln!("key threshold: none (below the quota)"),
        _ => outln!("p: {:.6e}", s.p()),
    }
    match map.grove() {
        Some(Grove::Regular(g)) => {
            let l = g.layout();
            outln!(
                "grove: regular, {} rows x {} places, {} m x {} m, heading {:.2} deg, {} trees present, trunk radius {} m",
                l.rows,
                l.trees_per_row,
                l.row_spacing_m,
                l.tree_spacing_m,
                l.heading_rad.to_degrees(),
                g.tree_count(),
                l.trunk_radius_m
            );
        }
        Some(Grove::List(t)) => outln!(
            "grove: {} trees, trunk radius {} m",
            t.tree_count(),
            t.trunk_radius_m()
        ),
        None => outln!("grove: none"),
    }
    match map.classifier() {
        Some(c) => outln!(
            "classifier: hits within delta {} m of the bark were structure; the rest tagged {}",
            c.delta_m(),
            c.tag().0
        ),
        None if map.grove().is_some() => {
            outln!(
                "classifier: delta not recorded (the map was not made by `grovemap map`, or by an older one)"
            );
        }
        None => {}
    }
    match map.grid() {
        Some(g) => {
            let e = g.extent();
            outln!(
                "grid: {} x {} cells of {} m, x {:.3} .. {:.3} m, y {:.3} .. {:.3} m",
                g.width(),
                g.height(),
                g.resolution_m(),
                e.min().x,
                e.max().x,
                e.min().y,
                e.max().y
            );
        }
        None => outln!("grid: none (pictures fit the stored points)"),
    }
    match map.looks() {
        Some(l) => {
            let ls = l.store();
            outln!(
                "looks (observation effort): {} stored of {} offered (quota {}, {}), p = {:.6e}; {} per m of free beam, {} s per scan; memory {} once loaded",
                ls.len(),
                ls.offered(),
                ls.quota().map_or("none".to_owned(), |c| c.to_string()),
                ls.policy(),
                ls.p(),
                l.config().looks_per_m(),
                l.config().scan_period_s(),
                human_bytes(l.memory_bytes())
            );
        }
        None => outln!("looks: none (only the hits layer)"),
    }
    outln!(
        "offered: {} valid observations in {} periods; rejected as invalid: {}",
        s.offered(),
        s.periods(),
        s.rejected_invalid()
    );
    let mut extent: Option<[f64; 6]> = None;
    let mut tags: BTreeMap<u16, u64> = BTreeMap::new();
    for o in s.iter() {
        let (x, y, t) = (o.position.x, o.position.y, o.time_s);
        let e = extent.get_or_insert([x, x, y, y, t, t]);
        *e = [
            e[0].min(x),
            e[1].max(x),
            e[2].min(y),
            e[3].max(y),
            e[4].min(t),
            e[5].max(t),
        ];
        *tags.entry(o.tag.0).or_default() += 1;
    }
    match extent {
        Some([x0, x1, y0, y1, t0, t1]) => {
            outln!("extent: x {x0:.3} .. {x1:.3} m, y {y0:.3} .. {y1:.3} m (world frame)");
            outln!("time: {t0:.3} .. {t1:.3} s");
            let list: Vec<String> = tags.iter().map(|(t, n)| format!("{t}: {n}")).collect();
            outln!("tags: {}", list.join(", "));
        }
        None => outln!("extent: no stored observations"),
    }
    if let Some(o) = s.origin() {
        outln!(
            "local frame: origin ({}, {}) m; index cells {} m; seed {}",
            o.x,
            o.y,
            s.cell_size(),
            s.seed()
        );
    }
    let (layout, cells) = s.index_layout();
    outln!(
        "memory: {} once loaded ({:.1} bytes per stored observation, index included; index {layout}, {cells} live cells)",
        human_bytes(s.memory_bytes()),
        s.memory_bytes() as f64 / s.len().max(1) as f64
    );
    let now = match map.bandwidth() {
        Ok(b) => format!("hx = {:.4} m, hy = {:.4} m", b.hx(), b.hy()),
        Err(e) => format!("not available ({e})"),
    };
    match map.bandwidth_choice() {
        BandwidthChoice::Fixed(_) => outln!("bandwidth: fixed, {now}"),
        BandwidthChoice::Rule(r) => outln!("bandwidth: {r:?} rule, now {now}"),
    }
    let acc = map.accuracy();
    outln!(
        "accuracy: eps = {:e} of the kernel peak (window radius {:.3} bandwidths)",
        acc.eps(),
        acc.radius()
    );
    Ok(())
}
