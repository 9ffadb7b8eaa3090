//! Point CSV files: `x,y[,t[,tag]]` per line, metres and seconds, optional header.

use std::path::Path;

use grovemap::{Observation, Tag};

use crate::error::{Error, Result};

/// Parses point CSV text: one observation per line as `x,y`, `x,y,t` or `x,y,t,tag` (metres,
/// seconds, a tag in 0..=65535). Blank lines and lines starting with `#` are skipped; a first
/// line that is not numeric is taken as a header. `path` only names the source in errors.
///
/// Errors name the line and the field: a wrong number of fields, a field that is not a
/// number, NaN or infinite values, a tag out of range.
///
/// ```
/// let obs = grovemap_io::parse_points_csv("x,y,t\n1.5,2,0.1\n# comment\n3,4,0.2\n", "-".as_ref())?;
/// assert_eq!(obs.len(), 2);
/// assert!(grovemap_io::parse_points_csv("1,nan\n", "-".as_ref()).is_err());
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
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let s = raw.trim();
        if s.is_empty() || s.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = s.split(',').map(str::trim).collect();
        let first_numeric = fields[0].parse::<f64>().is_ok();
        if !seen_data && !first_numeric {
            seen_data = true; // a header line
            continue;
        }
        seen_data = true;
        if !(2..=4).contains(&fields.len()) {
            return Err(err(
                line,
                format!(
                    "expected 2 to 4 fields (x,y[,t[,tag]]), found {}",
                    fields.len()
                ),
            ));
        }
        let names = ["x", "y", "t"];
        let mut v = [0.0f64; 3];
        for (i, f) in fields.iter().take(3).enumerate() {
            let x: f64 = f.parse().map_err(|_| {
                err(
                    line,
                    format!("field {} ({}) is not a number: {f:?}", i + 1, names[i]),
                )
            })?;
            if !x.is_finite() {
                return Err(err(
                    line,
                    format!(
                        "field {} ({}) is {x}, expected a finite number",
                        i + 1,
                        names[i]
                    ),
                ));
            }
            v[i] = x;
        }
        let tag = match fields.get(3) {
            Some(f) => f.parse::<u16>().map_err(|_| {
                err(
                    line,
                    format!("field 4 (tag) must be an integer 0..=65535: {f:?}"),
                )
            })?,
            None => 0,
        };
        out.push(Observation::new(v[0], v[1], v[2]).with_tag(Tag(tag)));
    }
    Ok(out)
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
        let e = parse_points_csv("1,inf\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("finite"));
        let e = parse_points_csv("1,2,0,70000\n", Path::new("p")).unwrap_err();
        assert!(e.to_string().contains("tag"));
    }

    #[test]
    fn a_header_is_only_allowed_first() {
        assert!(parse_points_csv("x,y\n1,2\nx,y\n", Path::new("p")).is_err());
        let obs = parse_points_csv("1,2,0.5,7\n", Path::new("p")).unwrap();
        assert_eq!(obs[0].tag, Tag(7));
        assert_eq!(obs[0].time_s, 0.5);
    }
}
