//! The scans-and-poses CSV: `t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,...`.

use grovemap::Pose2;

use super::{
    BeamLayout, LineResult, LogRecord, LogReport, Problem, ProblemKind, ScanRecord, check_beams,
    number, pose, range, show, time,
};

/// Writes the scans CSV header for scans of `n_ranges` beams
/// (`t,x,y,theta,angle_min,angle_increment,range_max,r0,...`), so that the reader checks every
/// row's range count.
pub fn write_scan_csv_header(w: &mut impl std::io::Write, n_ranges: usize) -> std::io::Result<()> {
    w.write_all(NAMES.join(",").as_bytes())?;
    for i in 0..n_ranges {
        write!(w, ",r{i}")?;
    }
    writeln!(w)
}

/// Writes one scan as a line of the scans CSV (see [`crate::LogReader`]): stamp `t_s`, the
/// sensor's world pose (`None`: empty fields), the ROS beam layout (`angle_min_rad`,
/// `angle_increment_rad`, 0 ahead, counter-clockwise), `range_max_m` and the ranges. Numbers
/// are written in Rust's shortest round-trip form, so the reader gets the same bits back.
pub fn write_scan_csv_line(
    w: &mut impl std::io::Write,
    t_s: f64,
    pose: Option<Pose2>,
    angle_min_rad: f64,
    angle_increment_rad: f64,
    range_max_m: f64,
    ranges_m: &[f32],
) -> std::io::Result<()> {
    write!(w, "{t_s},")?;
    match pose {
        Some(p) => write!(w, "{},{},{},", p.x_m, p.y_m, p.theta_rad)?,
        None => write!(w, ",,,")?,
    }
    write!(w, "{angle_min_rad},{angle_increment_rad},{range_max_m}")?;
    for r in ranges_m {
        write!(w, ",{r}")?;
    }
    writeln!(w)
}

/// Fields before the ranges.
const FIXED: usize = 7;
const NAMES: [&str; FIXED] = [
    "t",
    "x",
    "y",
    "theta",
    "angle_min",
    "angle_increment",
    "range_max",
];

/// Parser state: whether data has started, and the range count a header fixes.
#[derive(Debug, Default)]
pub(crate) struct ScanCsvParser {
    seen_data: bool,
    header_ranges: Option<usize>,
    /// A header with the columns in another order: for each field in the standard order
    /// (the seven [`NAMES`], then the ranges), the column it is in.
    columns: Option<Vec<usize>>,
    clock: super::ScanClock,
    /// Glitches confirmed since [`ScanCsvParser::take_glitches`] last ran.
    glitches: Vec<super::ClockGlitch>,
}

impl ScanCsvParser {
    /// The clock glitches confirmed since the last call (for restamping held scans).
    pub(crate) fn take_glitches(&mut self) -> Vec<super::ClockGlitch> {
        std::mem::take(&mut self.glitches)
    }

    pub(crate) fn parse_line(
        &mut self,
        line: u64,
        text: &str,
        report: &mut LogReport,
    ) -> LineResult {
        // A byte-order mark (spreadsheets write one) is not part of the first field.
        let s = text.trim_start_matches('\u{feff}').trim();
        if s.is_empty() || s.starts_with('#') {
            return Ok(None);
        }
        let mut fields: Vec<&str> = s.split(',').map(str::trim).collect();
        if !self.seen_data && super::is_header(&fields) {
            self.seen_data = true;
            self.columns = header_columns(&fields)?;
            let r_columns = fields
                .iter()
                .filter(|f| !NAMES.contains(f) && f.starts_with('r'))
                .count();
            if r_columns > 0 {
                self.header_ranges = Some(fields.len() - FIXED);
            }
            return Ok(None);
        }
        self.seen_data = true;
        if let Some(columns) = &self.columns
            && fields.len() >= columns.len()
        {
            // Into the standard order; fields past the header's columns are more ranges.
            let extra = fields.split_off(columns.len());
            fields = columns.iter().map(|&c| fields[c]).chain(extra).collect();
        }
        if fields.len() < FIXED + 1 {
            return Err(Problem::malformed(format!(
                "expected at least {} fields (t,x,y,theta,angle_min,angle_increment,range_max,r0,...), found {}",
                FIXED + 1,
                fields.len()
            )));
        }
        let n = fields.len() - FIXED;
        if let Some(h) = self.header_ranges
            && h != n
        {
            return Err(Problem::new(
                ProblemKind::WrongRangeCount,
                format!("the header names {h} ranges but this scan has {n}"),
            ));
        }
        let t = time(fields[0], NAMES[0])?;
        let pose = match (fields[1], fields[2], fields[3]) {
            ("", "", "") => None,
            (x, y, th) => Some(pose([x, y, th], "")?),
        };
        let angle_min = number(fields[4], NAMES[4])?;
        let inc = number(fields[5], NAMES[5])?;
        let range_max = number(fields[6], NAMES[6])?;
        if range_max <= 0.0 {
            return Err(Problem::malformed(format!(
                "range_max is {}, expected a positive number of metres",
                show(range_max)
            )));
        }
        check_beams(angle_min, inc, n, [NAMES[4], NAMES[5]])?;
        let ranges_m = fields[FIXED..]
            .iter()
            .enumerate()
            .map(|(i, f)| {
                if f.is_empty() {
                    Ok(f32::NAN)
                } else {
                    range(f, i)
                }
            })
            .collect::<Result<Vec<f32>, _>>()?;
        if let Some(glitch) = self.clock.admit(t, line)? {
            super::push_glitch(report, glitch);
            self.glitches.push(glitch);
        }
        Ok(Some(LogRecord::Scan(ScanRecord {
            line,
            stamp_s: t,
            ranges_m,
            layout: BeamLayout::Uniform {
                angle_min_rad: angle_min,
                angle_increment_rad: inc,
            },
            range_min_m: 0.0,
            range_max_m: range_max,
            pose,
        })))
    }
}

/// The columns of a header that names the seven fixed fields in another order (`None` when
/// they come first in the standard order, [`NAMES`]): for each field in the standard order,
/// its column; every other column is a range, in the file's order.
///
/// Errors (fatal: every row would be misread): a header of two or more columns with a fixed
/// field missing or named twice.
fn header_columns(header: &[&str]) -> Result<Option<Vec<usize>>, Problem> {
    // One field is no CSV header (another kind of file read as CSV): its rows will say so.
    if header.len() < 2 || (header.len() >= FIXED && header[..FIXED] == NAMES) {
        return Ok(None);
    }
    let mut fixed = Vec::with_capacity(FIXED);
    let mut missing = Vec::new();
    for name in NAMES {
        let at: Vec<usize> = (0..header.len()).filter(|&i| header[i] == name).collect();
        match at[..] {
            [i] => fixed.push(i),
            [] => missing.push(name),
            _ => {
                return Err(Problem::fatal(format!(
                    "the header names the column {name:?} {} times",
                    at.len()
                )));
            }
        }
    }
    if !missing.is_empty() {
        let shown: Vec<&str> = header.iter().take(12).copied().collect();
        return Err(Problem::fatal(format!(
            "the header {:?}{} has no column {}: a scans CSV names {} (in any order) and then one column per range; every row would be misread",
            shown.join(","),
            if header.len() > 12 { ",..." } else { "" },
            missing.join(", "),
            NAMES.join(",")
        )));
    }
    let ranges = (0..header.len()).filter(|i| !fixed.contains(i));
    Ok(Some(fixed.iter().copied().chain(ranges).collect()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::{LogFormat, LogOptions, LogReader, LogRecord, LogReport};

    fn read(text: &str) -> (Vec<LogRecord>, LogReport) {
        let (items, report) = read_all(text);
        (items.into_iter().map(Result::unwrap).collect(), report)
    }

    #[test]
    fn written_rows_read_back_bit_for_bit() {
        let mut text = Vec::new();
        super::write_scan_csv_header(&mut text, 3).unwrap();
        let pose = grovemap::Pose2::new(0.1 + 0.2, -3.0, 1.0 / 3.0);
        let ranges = [1.234_567_9f32, f32::NAN, 30.0];
        super::write_scan_csv_line(&mut text, 0.7, Some(pose), -1.5, 0.01, 30.0, &ranges).unwrap();
        super::write_scan_csv_line(&mut text, 0.8, None, -1.5, 0.01, 30.0, &ranges).unwrap();
        let (recs, rep) = read(std::str::from_utf8(&text).unwrap());
        assert_eq!(recs.len(), 2, "{rep:?}");
        let LogRecord::Scan(a) = &recs[0] else {
            panic!()
        };
        assert_eq!(a.pose, Some(pose));
        assert_eq!((a.stamp_s, a.range_max_m), (0.7, 30.0));
        assert_eq!(a.ranges_m[0], ranges[0]);
        assert!(a.ranges_m[1].is_nan());
        let LogRecord::Scan(b) = &recs[1] else {
            panic!()
        };
        assert!(b.pose.is_none());
    }

    #[test]
    fn a_byte_order_mark_is_ignored_and_a_line_with_a_number_is_no_header() {
        let (recs, rep) = read(
            "\u{feff}t,x,y,theta,angle_min,angle_increment,range_max,r0,r1\n\
             0.1,1,2,0.5,-1.57,1.57,30,1.0,2.0\n",
        );
        assert_eq!((recs.len(), rep.skipped()), (1, 0));
        // Headerless behind a BOM: the first line is a scan.
        let (recs, _) = read("\u{feff}0.1,1,2,0.5,-1.57,1.57,30,1.0,2.0\n");
        assert_eq!(recs.len(), 1);
        // Numbered range columns (pandas) after a named first column: still a header.
        let (recs, rep) = read(
            "t,x,y,theta,angle_min,angle_increment,range_max,0,1\n\
             0.1,1,2,0.5,-1.57,1.57,30,1.0,2.0\n",
        );
        assert_eq!((recs.len(), rep.skipped()), (1, 0), "{:?}", rep.problems);
        // A first line with a bad stamp is a malformed scan, not a header.
        let (recs, rep) =
            read("0..1,1,2,0.5,-1.57,1.57,30,1.0,2.0\n0.2,1,2,0.5,-1.57,1.57,30,1.0,2.0\n");
        assert_eq!((recs.len(), rep.malformed), (1, 1), "{:?}", rep.problems);
    }

    #[test]
    fn rows_header_and_missing_pose() {
        let (recs, rep) = read(
            "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,r2\n\
             0.1,1,2,0.5,-1.57,1.57,30,1.0,nan,\n\
             0.2,,,,-1.57,1.57,30,1,2,3\n",
        );
        assert_eq!(recs.len(), 2);
        let LogRecord::Scan(a) = &recs[0] else {
            panic!()
        };
        assert_eq!((a.line, a.ranges_m.len(), a.range_max_m), (2, 3, 30.0));
        assert!(a.ranges_m[1].is_nan() && a.ranges_m[2].is_nan());
        assert_eq!(a.pose.unwrap().theta_rad, 0.5);
        let LogRecord::Scan(b) = &recs[1] else {
            panic!()
        };
        assert!(b.pose.is_none());
        assert_eq!(rep.non_finite_ranges, 2);
        assert!(recs[0] != recs[1]);
    }

    #[test]
    fn malformed_rows_name_file_and_line() {
        let (recs, rep) = read(
            "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1\n\
             0.1,1,2,0.5,-1.57,1.57,30,1.0,2\n\
             0.2,1,2,0.5,-1.57,1.57,30,1.0\n\
             0.3,1,oops,0.5,-1.57,1.57,30,1.0,2\n\
             0.4,1,2\n\
             0.05,1,2,0.5,-1.57,1.57,30,1.0,2\n",
        );
        assert_eq!(recs.len(), 1);
        assert_eq!(
            (rep.wrong_range_count, rep.malformed, rep.time_backwards),
            (1, 2, 1)
        );
        let msgs: Vec<String> = rep.problems.iter().map(ToString::to_string).collect();
        assert!(msgs[0].starts_with("scans.csv:3: the header names 2 ranges but this scan has 1"));
        assert!(msgs[1].starts_with("scans.csv:4: y is not a number: \"oops\""));
        assert!(msgs[2].starts_with("scans.csv:5: expected at least 8 fields"));
        assert!(msgs[3].starts_with("scans.csv:6: time goes backwards"));
    }

    fn read_all(text: &str) -> (Vec<Result<LogRecord, crate::Error>>, LogReport) {
        let mut r = LogReader::new(
            text.as_bytes(),
            "scans.csv".as_ref(),
            LogFormat::ScanCsv,
            LogOptions::default(),
        )
        .unwrap();
        let items = r.by_ref().collect();
        (items, r.report().clone())
    }

    #[test]
    fn columns_are_taken_by_their_header_names() {
        let standard = "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1\n\
                        0.5,5,7,0.1,-1,0.5,30,2,3\n";
        let reordered = "x,y,r0,t,theta,range_max,angle_min,angle_increment,r1\n\
                         5,7,2,0.5,0.1,30,-1,0.5,3\n";
        let (a, _) = read(standard);
        let (b, rep) = read(reordered);
        assert_eq!(a, b, "{rep:?}");
        let LogRecord::Scan(s) = &b[0] else { panic!() };
        assert_eq!((s.stamp_s, s.ranges_m.clone()), (0.5, vec![2.0, 3.0]));
        assert_eq!(s.pose, Some(grovemap::Pose2::new(5.0, 7.0, 0.1)));
        // A header of other names would have every row misread: an error, not a guess.
        for (header, want) in [
            ("foo,bar,baz,a,b,c,d,e", "has no column t, x, y, theta"),
            (
                "t,x,y,theta,angle_min,angle_increment,t,r0",
                "names the column \"t\" 2 times",
            ),
        ] {
            let (items, _) = read_all(&format!("{header}\n0.5,5,7,0.1,-1,0.5,30,2\n"));
            assert_eq!(items.len(), 1, "{header}");
            let e = items[0].as_ref().unwrap_err().to_string();
            assert!(e.contains("scans.csv:1") && e.contains(want), "{e}");
        }
    }
}
