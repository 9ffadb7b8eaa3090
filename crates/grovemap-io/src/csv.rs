//! Point CSV files: `x,y[,t[,tag]]` per line, metres and seconds, optional header.

use std::path::Path;

use grovemap::{Observation, Tag};

use crate::error::{Error, Result};

/// Parses point CSV text: one observation per line as `x,y`, `x,y,t` or `x,y,t,tag` (metres,
/// seconds, a tag in 0..=65535). Blank lines and lines starting with `#` are skipped; a first
/// line whose first field is a name (not a number, with a letter in it) is taken as a header
/// (a byte-order mark before it is ignored; `1.2.3,4` is a data line with a bad field, not a
/// header). `path` only names the source in errors.
///
/// A header that names the columns picks them by name, in any order, among any number of
/// other columns (which are ignored): `x` or `x_m`, `y` or `y_m`, and optionally `t`, `t_s`
/// or `time` and `tag` (case-insensitive). So grovemap's own CSV outputs load as they are: a
/// `slam` run's `trajectory.csv` (`t,x,y,theta,odom_x,...`) and `trees.csv`
/// (`id,origin,x,y,sd_x,...`), Victoria Park's `landmarks.csv` (`id,x,y,sd_x,sd_y,hits`). A
/// header that names none of these columns leaves the positional layout above.
///
/// Errors name the line and the field: a wrong number of fields, a field that is not a
/// number, NaN or infinite values, a coordinate beyond [`crate::MAX_COORDINATE_M`] or a time
/// beyond [`crate::MAX_TIME_S`], a tag out of range, a header that names some columns but
/// not both `x` and `y`.
///
/// ```
/// let obs = grovemap_io::parse_points_csv("x,y,t\n1.5,2,0.1\n# comment\n3,4,0.2\n", "-".as_ref())?;
/// assert_eq!(obs.len(), 2);
/// assert!(grovemap_io::parse_points_csv("1,nan\n", "-".as_ref()).is_err());
/// let traj = grovemap_io::parse_points_csv("t,x,y,theta\n0.5,1,2,0.1\n", "-".as_ref())?;
/// assert_eq!((traj[0].position.x, traj[0].time_s), (1.0, 0.5));
/// # Ok::<(), grovemap_io::Error>(())
/// ```
pub fn parse_points_csv(text: &str, path: &Path) -> Result<Vec<Observation>> {
    let err = |line: usize, message: String| Error::Csv {
        line,
        message,
        path: path.to_path_buf(),
    };
    let mut out = Vec::new();
    let mut seen_data = false;
    let mut columns: Option<Columns> = None;
    // A byte-order mark (spreadsheets write one) is not part of the first field.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let s = raw.trim();
        if s.is_empty() || s.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = s.split(',').map(str::trim).collect();
        // A header's first field is a name: a first line with a bad number (`1.2.3,4`) is
        // data, and its bad field is reported rather than the row skipped as a header.
        if !seen_data && crate::log::is_header(&fields) {
            seen_data = true; // a header line
            columns = Columns::from_header(&fields).map_err(|m| err(line, m))?;
            continue;
        }
        seen_data = true;
        let positional =
            ["field 1 (x)", "field 2 (y)", "field 3 (t)", "field 4 (tag)"].map(String::from);
        let (picked, names): ([Option<&str>; 4], &[String; 4]) = match &columns {
            Some(c) => {
                if fields.len() != c.count {
                    return Err(err(
                        line,
                        format!(
                            "the header names {} columns, this line has {}",
                            c.count,
                            fields.len()
                        ),
                    ));
                }
                (
                    [
                        Some(fields[c.x]),
                        Some(fields[c.y]),
                        c.t.map(|i| fields[i]),
                        c.tag.map(|i| fields[i]),
                    ],
                    &c.names,
                )
            }
            None => {
                if !(2..=4).contains(&fields.len()) {
                    return Err(err(
                        line,
                        format!(
                            "expected 2 to 4 fields (x,y[,t[,tag]]), found {}",
                            fields.len()
                        ),
                    ));
                }
                (
                    [
                        Some(fields[0]),
                        Some(fields[1]),
                        fields.get(2).copied(),
                        fields.get(3).copied(),
                    ],
                    &positional,
                )
            }
        };
        let mut v = [0.0f64; 3];
        for (i, f) in picked.iter().take(3).enumerate() {
            let Some(f) = f else { continue };
            let x: f64 = f.parse().map_err(|_| {
                err(
                    line,
                    format!("{} is not a number: {}", names[i], crate::log::quote(f)),
                )
            })?;
            let limit = if i == 2 {
                crate::MAX_TIME_S
            } else {
                crate::MAX_COORDINATE_M
            };
            if !x.is_finite() {
                return Err(err(
                    line,
                    format!("{} is {x}, expected a finite number", names[i]),
                ));
            }
            if x.abs() > limit {
                return Err(err(
                    line,
                    format!(
                        "{} is {x:e}, beyond the {limit:e} a reader accepts",
                        names[i]
                    ),
                ));
            }
            v[i] = x;
        }
        let tag = match picked[3] {
            Some(f) => f.parse::<u16>().map_err(|_| {
                err(
                    line,
                    format!(
                        "{} must be an integer 0..=65535: {}",
                        names[3],
                        crate::log::quote(f)
                    ),
                )
            })?,
            None => 0,
        };
        out.push(Observation::new(v[0], v[1], v[2]).with_tag(Tag(tag)));
    }
    Ok(out)
}

/// The columns a header picks by name.
#[derive(Debug)]
struct Columns {
    /// Fields per line.
    count: usize,
    x: usize,
    y: usize,
    t: Option<usize>,
    tag: Option<usize>,
    /// The names of x, y, t and tag for messages (`field 3 (x)`).
    names: [String; 4],
}

impl Columns {
    /// The columns of a header, `None` when it names none of them (positional layout).
    fn from_header(fields: &[&str]) -> std::result::Result<Option<Self>, String> {
        let find = |names: &[&str]| {
            fields
                .iter()
                .position(|f| names.iter().any(|n| f.eq_ignore_ascii_case(n)))
        };
        let x = find(&["x", "x_m"]);
        let y = find(&["y", "y_m"]);
        let t = find(&["t", "t_s", "time"]);
        let tag = find(&["tag"]);
        match (x, y) {
            (Some(x), Some(y)) => Ok(Some(Self {
                count: fields.len(),
                x,
                y,
                t,
                tag,
                names: [("x", Some(x)), ("y", Some(y)), ("t", t), ("tag", tag)]
                    .map(|(n, i)| format!("field {} ({n})", i.map_or(0, |i| i + 1))),
            })),
            (None, None) if t.is_none() && tag.is_none() => Ok(None),
            _ => Err(format!(
                "the header {} names no {} column (expected x or x_m, and y or y_m)",
                crate::log::quote(&fields.join(",")),
                if x.is_none() { "x" } else { "y" }
            )),
        }
    }
}

/// Reads a point CSV file (see [`parse_points_csv`]).
pub fn read_points_csv(path: &Path) -> Result<Vec<Observation>> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        action: "reading",
        source,
        path: path.to_path_buf(),
    })?;
    parse_points_csv(&text, path)
}

/// Writes observations as `x,y,t,tag` CSV with a header, atomically.
pub fn write_observations_csv(
    path: &Path,
    obs: impl IntoIterator<Item = Observation>,
) -> Result<()> {
    use std::io::Write as _;
    crate::write_atomic(path, |w| {
        writeln!(w, "x,y,t,tag")?;
        for o in obs {
            writeln!(
                w,
                "{},{},{},{}",
                o.position.x, o.position.y, o.time_s, o.tag.0
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_line_and_field() {
        let e = parse_points_csv("x,y\n1,2\n3,abc\n", Path::new("pts.csv")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("pts.csv:3:") && msg.contains("(y)"),
            "{msg}"
        );
        let e = parse_points_csv("1,2,3,4,5\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("found 5"));
        let e = parse_points_csv("1e300,2\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("beyond"), "{e}");
        let e = parse_points_csv("1,2,3,4,5\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("found 5"));
        let e = parse_points_csv("1,inf\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("finite"));
        let e = parse_points_csv("1,2,0,70000\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("tag"));
    }

    #[test]
    fn a_byte_order_mark_is_ignored_and_a_line_with_a_number_is_no_header() {
        let p = Path::new("p.csv");
        // Headerless and with a header, behind the BOM a spreadsheet writes.
        assert_eq!(parse_points_csv("\u{feff}1,2\n3,4\n", p).unwrap().len(), 2);
        let named = parse_points_csv("\u{feff}y,x\n1,2\n", p).unwrap();
        assert_eq!((named[0].position.x, named[0].position.y), (2.0, 1.0));
        // A first line with a bad number is reported, not skipped as a header.
        let e = parse_points_csv("1.2.3,4\n3,4\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.csv:1:") && e.contains("1.2.3"), "{e}");
        // A header of other names still leaves the positional layout.
        assert_eq!(parse_points_csv("east,north\n1,2\n", p).unwrap().len(), 1);
    }

    #[test]
    fn issue_16_a_header_picks_the_columns_by_name() {
        // grovemap slam's trajectory.csv and trees.csv, Victoria Park's landmarks.csv.
        let traj = parse_points_csv(
            "t,x,y,theta,odom_x,odom_y,odom_theta\n0.5,1,2,0.1,1.1,2.1,0.2\n",
            Path::new("trajectory.csv"),
        )
        .unwrap();
        assert_eq!(
            (traj[0].position.x, traj[0].position.y, traj[0].time_s),
            (1.0, 2.0, 0.5)
        );
        let trees = parse_points_csv(
            "id,origin,x,y,sd_x,sd_y,hits,prior_x,prior_y,is_tree\n0,prior,3,4,0.1,0.1,7,3,4,1\n1,mapped,5,6,0.2,0.2,3,,,0\n",
            Path::new("trees.csv"),
        )
        .unwrap();
        assert_eq!(trees.len(), 2);
        assert_eq!((trees[1].position.x, trees[1].position.y), (5.0, 6.0));
        let lm = parse_points_csv(
            "id,x,y,sd_x,sd_y,hits\n4,-1.5,2.5,0.3,0.3,12\n",
            Path::new("landmarks.csv"),
        )
        .unwrap();
        assert_eq!(lm[0].position.x, -1.5);
        let m = parse_points_csv("Y_M,X_M\n1,2\n", Path::new("p")).unwrap();
        assert_eq!((m[0].position.x, m[0].position.y), (2.0, 1.0));
        // A header naming some columns but not x and y is an error, naming it.
        let e = parse_points_csv("id,true_x,true_y,t\n0,1,2,3\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("names no x column"), "{e}");
        // A header naming none of them keeps the positional layout.
        let a = parse_points_csv("a,b,c\n1,2,3\n", Path::new("p")).unwrap();
        assert_eq!(a[0].time_s, 3.0);
        let e = parse_points_csv("t,x,y\n1,2\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("names 3 columns"), "{e}");
    }

    #[test]
    fn a_header_is_only_allowed_first() {
        assert!(parse_points_csv("x,y\n1,2\nx,y\n", Path::new("p")).is_err());
        let obs = parse_points_csv("1,2,0.5,7\n", Path::new("p")).unwrap();
        assert_eq!(obs[0].tag, Tag(7));
        assert_eq!(obs[0].time_s, 0.5);
    }
}
