//! Grove files: a regular plantation in TOML, or a CSV of tree positions.
//!
//! A regular grove (the paper's Fig. 2 geometry shown; every key but `rows` and
//! `trees_per_row` has this default):
//!
//! ```toml
//! rows = 9
//! trees_per_row = 14
//! row_spacing_m = 6.0
//! tree_spacing_m = 4.0
//! origin_m = [0.0, 0.0]        # tree 0 of row 0, world frame
//! heading_deg = 0.0            # direction of the rows, counter-clockwise from +x
//! trunk_radius_m = 0.15
//! missing = [[1, 2], [3, 5]]   # optional: [row, tree] places without a tree
//!
//! [[correction]]               # optional, repeatable: a tree's offset from its place
//! row = 2
//! tree = 4
//! offset_m = [0.10, -0.05]     # world frame, metres
//! ```
//!
//! A grove given tree by tree: `trees = [[x, y], ...]` with `trunk_radius_m`, in TOML, or a
//! CSV of `x,y` lines (the points CSV format) with the trunk radius given separately.

use std::path::Path;

use grovemap::{
    Grove, GroveLayout, NearestTree as _, Point2, RegularGrove, TreeId, TreeList, Vector2,
};
use serde::Deserialize;

use crate::error::{Error, Result};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GroveToml {
    rows: Option<u32>,
    trees_per_row: Option<u32>,
    #[serde(default = "row_spacing")]
    row_spacing_m: f64,
    #[serde(default = "tree_spacing")]
    tree_spacing_m: f64,
    #[serde(default)]
    origin_m: [f64; 2],
    #[serde(default)]
    heading_deg: f64,
    #[serde(default = "trunk_radius")]
    trunk_radius_m: f64,
    #[serde(default)]
    missing: Vec<[u32; 2]>,
    #[serde(default)]
    correction: Vec<CorrectionToml>,
    trees: Option<Vec<[f64; 2]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CorrectionToml {
    row: u32,
    tree: u32,
    offset_m: [f64; 2],
}

/// The largest `heading_deg` magnitude a grove TOML may give (a full turn either way).
const MAX_HEADING_DEG: f64 = 360.0;

fn row_spacing() -> f64 {
    grovemap::grove::PAPER_ROW_SPACING_M
}
fn tree_spacing() -> f64 {
    grovemap::grove::PAPER_TREE_SPACING_M
}
fn trunk_radius() -> f64 {
    0.15
}

/// Parses a grove TOML text (see the module docs); `path` only names the source in errors.
///
/// ```
/// use grovemap::NearestTree as _;
/// let g = grovemap_io::parse_grove_toml("rows = 2\ntrees_per_row = 3\nmissing = [[0, 1]]\n", "g.toml".as_ref())?;
/// assert_eq!(g.tree_count(), 5);
/// # Ok::<(), grovemap_io::Error>(())
/// ```
pub fn parse_grove_toml(text: &str, path: &Path) -> Result<Grove> {
    let invalid = |message: String| Error::Grove {
        message,
        path: path.to_path_buf(),
    };
    let g: GroveToml = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
    let core = |e: grovemap::Error| invalid(e.to_string());
    match (g.trees, g.rows, g.trees_per_row) {
        (Some(trees), None, None) => {
            if !g.missing.is_empty() || !g.correction.is_empty() {
                return Err(invalid(
                    "`missing` and `correction` belong to a regular grove, not a tree list".into(),
                ));
            }
            if trees.is_empty() {
                return Err(invalid("`trees = []`: no trees".into()));
            }
            let pts = trees.iter().map(|&[x, y]| Point2::new(x, y)).collect();
            Ok(Grove::List(
                TreeList::new(pts, g.trunk_radius_m).map_err(core)?,
            ))
        }
        (None, Some(rows), Some(trees_per_row)) => {
            if !g.heading_deg.is_finite() || g.heading_deg.abs() > MAX_HEADING_DEG {
                return Err(invalid(format!(
                    "heading_deg = {}: expected a finite direction within [-{MAX_HEADING_DEG}, {MAX_HEADING_DEG}] degrees",
                    crate::log::show(g.heading_deg)
                )));
            }
            let layout = GroveLayout {
                rows,
                trees_per_row,
                row_spacing_m: g.row_spacing_m,
                tree_spacing_m: g.tree_spacing_m,
                origin: Point2::new(g.origin_m[0], g.origin_m[1]),
                heading_rad: g.heading_deg.to_radians(),
                trunk_radius_m: g.trunk_radius_m,
            };
            let missing: Vec<(u32, u32)> = g.missing.iter().map(|&[r, t]| (r, t)).collect();
            let mut grove = RegularGrove::new(layout)
                .and_then(|gr| gr.with_missing(&missing))
                .map_err(core)?;
            for c in &g.correction {
                let id = grove.id(c.row, c.tree).map_err(core)?;
                grove
                    .set_correction(id, Vector2::new(c.offset_m[0], c.offset_m[1]))
                    .map_err(core)?;
            }
            Ok(Grove::Regular(grove))
        }
        _ => Err(invalid(
            "expected either `rows` and `trees_per_row` (a regular grove) or `trees` (a list)"
                .into(),
        )),
    }
}

/// Reads a grove file: TOML (`.toml`, see the module docs) or a CSV of `x,y` tree positions
/// with trunks of `csv_trunk_radius_m`.
pub fn read_grove(path: &Path, csv_trunk_radius_m: f64) -> Result<Grove> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        action: "reading",
        source,
        path: path.to_path_buf(),
    })?;
    let Ok(text) = std::str::from_utf8(&bytes) else {
        // Binary: say what it looks like, rather than "not valid UTF-8".
        let what = if bytes.starts_with(&crate::MAP_MAGIC) {
            "a grovemap map file (its grove is used by `grovemap map --append`)"
        } else if bytes.starts_with(crate::rosbag::MCAP_MAGIC) {
            "a ROS 2 bag (MCAP)"
        } else {
            "a binary file"
        };
        return Err(Error::Grove {
            message: format!("not a grove file (TOML or a CSV of tree positions): it is {what}"),
            path: path.to_path_buf(),
        });
    };
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    if is_toml {
        return parse_grove_toml(text, path);
    }
    let trees: Vec<Point2> = crate::parse_points_csv(text, path)?
        .into_iter()
        .map(|o| o.position)
        .collect();
    if trees.is_empty() {
        return Err(Error::Grove {
            message: "no trees".into(),
            path: path.to_path_buf(),
        });
    }
    TreeList::new(trees, csv_trunk_radius_m)
        .map(Grove::List)
        .map_err(|e| Error::Grove {
            message: e.to_string(),
            path: path.to_path_buf(),
        })
}

/// A grove as the TOML text [`parse_grove_toml`] reads back: a regular grove's layout, its
/// missing places and its non-zero corrections (world frame), or a tree list. Numbers are
/// written in their shortest exact form, so positions read back equal to the last bit (the
/// heading goes through degrees: to within 1e-15 rad).
///
/// ```
/// use grovemap::{Grove, GroveLayout, RegularGrove};
/// let g = Grove::Regular(RegularGrove::new(GroveLayout { trunk_radius_m: 0.15, ..GroveLayout::paper(3, 4) })?
///     .with_missing(&[(1, 2)])?);
/// let text = grovemap_io::format_grove_toml(&g);
/// let back = grovemap_io::parse_grove_toml(&text, "g.toml".as_ref())?;
/// assert_eq!(back.positions(), g.positions());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn format_grove_toml(grove: &Grove) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    match grove {
        Grove::Regular(g) => {
            let l = g.layout();
            let _ = write!(
                s,
                "rows = {}\ntrees_per_row = {}\nrow_spacing_m = {:?}\ntree_spacing_m = {:?}\norigin_m = [{:?}, {:?}]\nheading_deg = {:?}\ntrunk_radius_m = {:?}\n",
                l.rows,
                l.trees_per_row,
                l.row_spacing_m,
                l.tree_spacing_m,
                l.origin.x,
                l.origin.y,
                l.heading_rad.to_degrees(),
                l.trunk_radius_m
            );
            let ids = (0..g.place_count() as u32).map(TreeId);
            let missing: Vec<String> = ids
                .clone()
                .filter(|&id| !g.is_present(id))
                .filter_map(|id| g.row_tree(id))
                .map(|(r, t)| format!("[{r}, {t}]"))
                .collect();
            if !missing.is_empty() {
                let _ = writeln!(s, "missing = [{}]", missing.join(", "));
            }
            for id in ids {
                let (Some(p), Some(n), Some((row, tree))) =
                    (g.tree_position(id), g.nominal_position(id), g.row_tree(id))
                else {
                    continue;
                };
                let d = p - n;
                if d.x != 0.0 || d.y != 0.0 {
                    let _ = write!(
                        s,
                        "\n[[correction]]\nrow = {row}\ntree = {tree}\noffset_m = [{:?}, {:?}]\n",
                        d.x, d.y
                    );
                }
            }
        }
        Grove::List(l) => {
            let _ = writeln!(s, "trunk_radius_m = {:?}", l.trunk_radius_m());
            let trees: Vec<String> = l
                .positions()
                .iter()
                .map(|p| format!("[{:?}, {:?}]", p.x, p.y))
                .collect();
            let _ = writeln!(s, "trees = [{}]", trees.join(", "));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formatted_groves_read_back_tree_for_tree() {
        let layout = GroveLayout {
            origin: Point2::new(-3.25, 1e-3),
            heading_rad: 0.3,
            trunk_radius_m: 0.12,
            ..GroveLayout::paper(4, 5)
        };
        let mut g = RegularGrove::new(layout)
            .unwrap()
            .with_missing(&[(0, 0), (3, 4)])
            .unwrap();
        g.set_correction(TreeId(7), Vector2::new(0.1, -0.037))
            .unwrap();
        let list = TreeList::new(vec![Point2::new(0.1, 0.2), Point2::new(-5.0, 7.5)], 0.2).unwrap();
        for grove in [Grove::Regular(g), Grove::List(list)] {
            let text = format_grove_toml(&grove);
            let back = parse_grove_toml(&text, Path::new("g.toml")).unwrap();
            assert_eq!(back.tree_count(), grove.tree_count(), "{text}");
            assert_eq!(back.trunk_radius_m(), grove.trunk_radius_m());
            for (a, b) in back.positions().iter().zip(grove.positions()) {
                assert!((a - b).norm() < 1e-12, "{a} {b}\n{text}");
            }
        }
    }

    #[test]
    fn regular_and_list_groves_parse() {
        let g = parse_grove_toml(
            "rows = 3\ntrees_per_row = 4\nheading_deg = 90\nmissing = [[2, 3]]\n\n[[correction]]\nrow = 0\ntree = 1\noffset_m = [0.5, 0.0]\n",
            Path::new("g.toml"),
        )
        .unwrap();
        assert_eq!(g.tree_count(), 11);
        // Rows along +y (heading 90 deg): tree 1 of row 0 sits 4 m up, moved 0.5 m along x.
        let p = g.positions()[1];
        assert!((p.x - 0.5).abs() < 1e-9 && (p.y - 4.0).abs() < 1e-9, "{p}");
        let l = parse_grove_toml(
            "trees = [[1, 2], [3, 4]]\ntrunk_radius_m = 0.2\n",
            Path::new("l.toml"),
        )
        .unwrap();
        assert_eq!(l.tree_count(), 2);
        assert_eq!(l.trunk_radius_m(), 0.2);
    }

    #[test]
    fn mistakes_are_named() {
        for (text, needle) in [
            ("rows = 3\n", "either"),
            ("rows = 3\ntrees_per_row = 2\nspacing = 1\n", "spacing"),
            ("trees = [[1, 2]]\nmissing = [[0, 0]]\n", "regular grove"),
            ("rows = 0\ntrees_per_row = 2\n", "rows"),
            ("rows = 2\ntrees_per_row = 2\nmissing = [[5, 0]]\n", "5"),
            // Issue 13: garbage values are refused, as an empty CSV grove is.
            (
                "rows = 2\ntrees_per_row = 2\nheading_deg = 1e300\n",
                "heading_deg",
            ),
            ("trees = []\n", "no trees"),
            ("trees = [[1e300, 0]]\n", "1"),
        ] {
            let e = parse_grove_toml(text, Path::new("bad.toml")).unwrap_err();
            let m = e.to_string();
            assert!(
                m.starts_with("bad.toml") && m.contains(needle),
                "{text:?}: {m}"
            );
        }
    }
}
