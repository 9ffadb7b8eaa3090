//! CARMEN text logs: `FLASER`/`RLASER`, `ROBOTLASER1`, `ODOM`, `PARAM` (see the module docs
//! of [`crate::LogReader`]'s module for the layouts and quirks).

use std::f64::consts::{FRAC_PI_2, PI};

use super::{
    BeamLayout, ClockGlitch, DEFAULT_CARMEN_RANGE_MAX_M, LineResult, LogOptions, LogRecord,
    LogReport, OdomRecord, Problem, ProblemKind, ScanClock, ScanRecord, check_beams, number, pose,
    push_glitch, quote, range, show, time,
};

/// Parser state: the range limit from the options or the log, and the last scan stamp.
#[derive(Debug)]
pub(crate) struct CarmenParser {
    range_max_override_m: Option<f64>,
    param_range_max_m: Option<f64>,
    nominal_period_s: f64,
    /// The scans' clock (its last stamp also stamps all-zero scans and odometry).
    clock: ScanClock,
    /// Glitches confirmed since [`CarmenParser::take_glitches`] last ran.
    glitches: Vec<ClockGlitch>,
}

impl CarmenParser {
    pub(crate) fn new(options: &LogOptions) -> Self {
        Self {
            range_max_override_m: options.range_max_m,
            param_range_max_m: None,
            nominal_period_s: options.nominal_period_s,
            clock: ScanClock::default(),
            glitches: Vec::new(),
        }
    }

    pub(crate) fn parse_line(
        &mut self,
        line: u64,
        text: &str,
        report: &mut LogReport,
    ) -> LineResult {
        let s = text.trim();
        if s.is_empty() || s.starts_with('#') {
            return Ok(None);
        }
        let tok: Vec<&str> = s.split_whitespace().collect();
        match tok[0] {
            "FLASER" | "RLASER" => self.flaser(line, &tok, report),
            "ROBOTLASER1" => self.robotlaser(line, &tok, report),
            "ODOM" => self.odom(line, &tok, report),
            "PARAM" => {
                report.params += 1;
                if tok.get(1) == Some(&"robot_front_laser_max") {
                    let field = tok.get(2).copied().unwrap_or_default();
                    match field.parse::<f64>() {
                        Ok(v) if v.is_finite() && v > 0.0 => self.param_range_max_m = Some(v),
                        _ => {
                            return Err(Problem::malformed(format!(
                                "PARAM robot_front_laser_max is {}, expected a positive number of metres; FLASER scans use {} m",
                                quote(field),
                                self.range_max_m()
                            )));
                        }
                    }
                }
                Ok(None)
            }
            other if !is_message_name(other) => Err(Problem::malformed(format!(
                "not a CARMEN message: the line starts with {}, not a message name",
                quote(other)
            ))),
            other => {
                *report.other.entry(other.to_owned()).or_default() += 1;
                Ok(None)
            }
        }
    }

    /// The clock glitches confirmed since the last call (for restamping held scans).
    pub(crate) fn take_glitches(&mut self) -> Vec<ClockGlitch> {
        std::mem::take(&mut self.glitches)
    }

    /// The maximum range FLASER scans get now.
    fn range_max_m(&self) -> f64 {
        self.range_max_override_m
            .or(self.param_range_max_m)
            .unwrap_or(DEFAULT_CARMEN_RANGE_MAX_M)
    }

    /// The scan's time stamp: the IPC stamp, a substitute for all-zero stamps, or a problem
    /// when it goes back.
    fn scan_stamp(
        &mut self,
        line: u64,
        ipc: f64,
        logger: f64,
        report: &mut LogReport,
    ) -> Result<f64, Problem> {
        let t = if ipc == 0.0 && logger == 0.0 {
            report.substituted_stamps += 1;
            self.clock
                .last()
                .map_or(0.0, |last| last + self.nominal_period_s)
        } else {
            ipc
        };
        if let Some(glitch) = self.clock.admit(t, line)? {
            push_glitch(report, glitch);
            self.glitches.push(glitch);
        }
        Ok(t)
    }

    fn flaser(&mut self, line: u64, tok: &[&str], report: &mut LogReport) -> LineResult {
        let word = tok[0];
        let Some(count) = tok.get(1) else {
            return Err(Problem::malformed(format!(
                "truncated {word} line: no range count"
            )));
        };
        let n: usize = count.parse().map_err(|_| {
            Problem::malformed(format!(
                "{word} range count is not a non-negative integer: {}",
                quote(count)
            ))
        })?;
        let expected = n.saturating_add(11);
        if tok.len() != expected {
            // A complete tail (6 pose numbers, stamp, host, logger stamp) with another count
            // of ranges is a wrong count; otherwise the line is cut short or garbled.
            let len = tok.len();
            let complete_tail = len >= 11
                && tok[len - 9..len - 3]
                    .iter()
                    .chain([&tok[len - 3], &tok[len - 1]])
                    .all(|f| f.parse::<f64>().is_ok())
                && tok[len - 2].parse::<f64>().is_err();
            return Err(if complete_tail {
                Problem::new(
                    ProblemKind::WrongRangeCount,
                    format!("{word} declares {n} ranges but has {}", len - 11),
                )
            } else if len < expected {
                Problem::malformed(format!(
                    "truncated {word} line: expected {expected} fields ({n} ranges + 11), found {len}"
                ))
            } else {
                Problem::malformed(format!(
                    "{word} line has {len} fields, expected {expected} ({n} ranges + 11)"
                ))
            });
        }
        if n < 2 {
            return Err(Problem::malformed(format!(
                "{word} with {n} ranges: at least 2 are needed to know the beam spacing"
            )));
        }
        let ranges_m = tok[2..2 + n]
            .iter()
            .enumerate()
            .map(|(i, f)| range(f, i))
            .collect::<Result<Vec<f32>, _>>()?;
        let p = &tok[2 + n..];
        let pose = pose([p[0], p[1], p[2]], "laser ")?;
        super::pose([p[3], p[4], p[5]], "odometry ")?;
        let ipc = time(p[6], "ipc timestamp")?;
        let logger = time(p[8], "logger timestamp")?;
        let stamp_s = self.scan_stamp(line, ipc, logger, report)?;
        // 180 beams over 180 deg would overlap at the ends: CARMEN uses pi/n for even counts
        // (179 deg of view for 180 beams) and pi/(n-1) for odd counts (181 beams, 180 deg).
        let inc = if n.is_multiple_of(2) {
            PI / n as f64
        } else {
            PI / (n - 1) as f64
        };
        Ok(Some(LogRecord::Scan(ScanRecord {
            line,
            stamp_s,
            ranges_m,
            layout: BeamLayout::Uniform {
                angle_min_rad: -FRAC_PI_2,
                angle_increment_rad: inc,
            },
            range_min_m: 0.0,
            range_max_m: self.range_max_m(),
            pose: Some(pose),
        })))
    }

    fn robotlaser(&mut self, line: u64, tok: &[&str], report: &mut LogReport) -> LineResult {
        let truncated = |len: usize, need: usize| {
            Problem::malformed(format!(
                "truncated ROBOTLASER1 line: expected at least {need} fields, found {len}"
            ))
        };
        if tok.len() < 9 {
            return Err(truncated(tok.len(), 9));
        }
        let start = number(tok[2], "start angle")?;
        let resolution = number(tok[4], "angular resolution")?;
        let range_max = number(tok[5], "maximum range")?;
        let n: usize = tok[8].parse().map_err(|_| {
            Problem::malformed(format!(
                "ROBOTLASER1 range count is not a non-negative integer: {}",
                quote(tok[8])
            ))
        })?;
        if tok.len() < n.saturating_add(10) {
            return Err(truncated(tok.len(), n.saturating_add(24)));
        }
        let m: usize = tok[9 + n].parse().map_err(|_| {
            Problem::malformed(format!(
                "ROBOTLASER1 remission count is not a non-negative integer: {} (is the range count {n} right?)",
                quote(tok[9 + n])
            ))
        })?;
        let expected = n.saturating_add(m).saturating_add(24);
        if tok.len() != expected {
            return Err(if tok.len() < expected {
                truncated(tok.len(), expected)
            } else {
                Problem::new(
                    ProblemKind::WrongRangeCount,
                    format!(
                        "ROBOTLASER1 line has {} fields, expected {expected} ({n} ranges, {m} remissions + 24)",
                        tok.len()
                    ),
                )
            });
        }
        if n == 0 {
            return Err(Problem::malformed("ROBOTLASER1 with no ranges"));
        }
        if range_max <= 0.0 {
            return Err(Problem::malformed(format!(
                "ROBOTLASER1 maximum range is {}, expected a positive number of metres",
                show(range_max)
            )));
        }
        check_beams(
            start,
            resolution,
            n,
            ["ROBOTLASER1 start angle", "ROBOTLASER1 angular resolution"],
        )?;
        let ranges_m = tok[9..9 + n]
            .iter()
            .enumerate()
            .map(|(i, f)| range(f, i))
            .collect::<Result<Vec<f32>, _>>()?;
        let p = &tok[10 + n + m..];
        let pose = pose([p[0], p[1], p[2]], "laser ")?;
        let ipc = time(p[11], "ipc timestamp")?;
        let logger = time(p[13], "logger timestamp")?;
        let stamp_s = self.scan_stamp(line, ipc, logger, report)?;
        Ok(Some(LogRecord::Scan(ScanRecord {
            line,
            stamp_s,
            ranges_m,
            layout: BeamLayout::Uniform {
                angle_min_rad: start,
                angle_increment_rad: resolution,
            },
            range_min_m: 0.0,
            range_max_m: self.range_max_override_m.unwrap_or(range_max),
            pose: Some(pose),
        })))
    }

    fn odom(&mut self, line: u64, tok: &[&str], report: &mut LogReport) -> LineResult {
        if tok.len() != 10 {
            return Err(Problem::malformed(format!(
                "ODOM line has {} fields, expected 10 (ODOM x y theta tv rv accel timestamp host logger_timestamp)",
                tok.len()
            )));
        }
        let pose = pose([tok[1], tok[2], tok[3]], "odometry ")?;
        let ipc = time(tok[7], "ipc timestamp")?;
        let logger = time(tok[9], "logger timestamp")?;
        let stamp_s = if ipc == 0.0 && logger == 0.0 {
            report.substituted_odometry_stamps += 1;
            self.clock.last().unwrap_or(0.0)
        } else {
            ipc
        };
        Ok(Some(LogRecord::Odometry(OdomRecord {
            line,
            stamp_s,
            pose,
        })))
    }
}

/// Whether a word can name a CARMEN message (`FLASER`, `ROBOTLASER1`, ...): a letter, then
/// letters, digits or underscores. A line starting with a number is not a message.
fn is_message_name(word: &str) -> bool {
    let mut chars = word.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::{LogFormat, LogOptions, LogReader, LogRecord, ProblemKind};

    fn read(text: &str) -> (Vec<LogRecord>, super::super::LogReport) {
        let mut r = LogReader::new(
            text.as_bytes(),
            "test.log".as_ref(),
            LogFormat::Carmen,
            LogOptions::default(),
        )
        .unwrap();
        let recs = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
        (recs, r.report().clone())
    }

    fn strict_error(text: &str) -> String {
        let r = LogReader::new(
            text.as_bytes(),
            "test.log".as_ref(),
            LogFormat::Carmen,
            LogOptions {
                strict: true,
                ..LogOptions::default()
            },
        )
        .unwrap();
        let err = r.into_iter().find_map(|x| x.err()).expect("an error");
        err.to_string()
    }

    const GOOD: &str = "FLASER 4 1 2 3 4 0.5 0.25 0.1 0.5 0.25 0.1 12.5 pippo 12.6";

    #[test]
    fn a_byte_order_mark_before_the_first_line_is_ignored_and_sniffed_past() {
        let text = format!("\u{feff}{GOOD}\n{GOOD}\n");
        let (recs, rep) = read(&text);
        assert_eq!((recs.len(), rep.skipped()), (2, 0), "{:?}", rep.problems);
        let path = std::env::temp_dir().join(format!("grovemap-bom-{}.log", std::process::id()));
        std::fs::write(&path, &text).unwrap();
        assert_eq!(
            super::super::sniff_format(&path).unwrap(),
            LogFormat::Carmen
        );
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn flaser_fields() {
        let (recs, rep) = read(&format!(
            "# comment\nPARAM robot_front_laser_max 30 nohost 0\n{GOOD}\nNEFF 3\n"
        ));
        assert_eq!(recs.len(), 1);
        let LogRecord::Scan(s) = &recs[0] else {
            panic!()
        };
        assert_eq!(s.line, 3);
        assert_eq!(s.ranges_m, vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.stamp_s, 12.5);
        assert_eq!(s.range_max_m, 30.0);
        let pose = s.pose.unwrap();
        assert_eq!((pose.x_m, pose.y_m, pose.theta_rad), (0.5, 0.25, 0.1));
        let g = s.geometry().unwrap();
        assert!((g.beam_angle_robot_rad(0).unwrap() + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((g.beam_angle_robot_rad(2).unwrap()).abs() < 1e-12); // pi/4 steps
        assert_eq!((rep.params, rep.other["NEFF"], rep.lines), (1, 1, 4));
    }

    #[test]
    fn truncated_line_is_counted_and_named() {
        let (recs, rep) = read(&format!("{GOOD}\nFLASER 4 1 2 3\n"));
        assert_eq!(recs.len(), 1);
        assert_eq!(rep.malformed, 1);
        let msg = rep.problems[0].to_string();
        assert!(
            msg.starts_with("test.log:2: truncated FLASER line"),
            "{msg}"
        );
        let msg = strict_error(&format!("{GOOD}\nFLASER 4 1 2 3\n"));
        assert!(msg.starts_with("test.log:2: truncated FLASER"), "{msg}");
    }

    #[test]
    fn non_numeric_field_is_named() {
        let bad = GOOD.replace(" 0.25 0.1 0.5", " zz 0.1 0.5");
        let msg = strict_error(&bad);
        assert!(
            msg.contains("test.log:1: laser y is not a number: \"zz\""),
            "{msg}"
        );
        let msg = strict_error("FLASER x 1 2");
        assert!(msg.contains("test.log:1: FLASER range count"), "{msg}");
        let msg = strict_error("FLASER 4 1 two 3 4 0.5 0.25 0.1 0.5 0.25 0.1 12.5 pippo 12.6");
        assert!(msg.contains("test.log:1: range 1 is not a number"), "{msg}");
    }

    #[test]
    fn wrong_range_count_is_skipped() {
        let bad = GOOD.replace("FLASER 4 1 2 3 4", "FLASER 5 1 2 3 4");
        let (recs, rep) = read(&format!("{bad}\n{GOOD}\n"));
        assert_eq!(recs.len(), 1);
        assert_eq!(rep.wrong_range_count, 1);
        assert_eq!(rep.problems[0].kind, ProblemKind::WrongRangeCount);
        assert!(
            rep.problems[0]
                .to_string()
                .starts_with("test.log:1: FLASER declares 5 ranges but has 4"),
            "{}",
            rep.problems[0]
        );
    }

    #[test]
    fn nan_ranges_pass_nan_pose_skips() {
        let nan_range = GOOD.replace("FLASER 4 1 2", "FLASER 4 nan 2");
        let nan_pose = GOOD.replace(" 0.5 0.25 0.1 0.5", " nan 0.25 0.1 0.5");
        let (recs, rep) = read(&format!("{nan_range}\n{nan_pose}\n"));
        assert_eq!(recs.len(), 1);
        assert_eq!((rep.non_finite_ranges, rep.non_finite), (1, 1));
        assert!(rep.problems[0].message.contains("laser x is NaN"));
    }

    #[test]
    fn backward_and_zero_stamps() {
        let later = GOOD.replace("12.5 pippo", "13.5 pippo");
        let (recs, rep) = read(&format!("{later}\n{GOOD}\n{later}\n"));
        assert_eq!(recs.len(), 2);
        assert_eq!(rep.time_backwards, 1);
        assert!(rep.problems[0].message.contains("time goes backwards"));

        let zero = GOOD.replace("12.5 pippo 12.6", "0 lion 0");
        let odom = "ODOM 1 2 3 0 0 0 0 lion 0";
        let (recs, rep) = read(&format!("{zero}\n{odom}\n{zero}\n{zero}\n"));
        let stamps: Vec<f64> = recs
            .iter()
            .map(|r| match r {
                LogRecord::Scan(s) => s.stamp_s,
                LogRecord::Odometry(o) => o.stamp_s,
                LogRecord::Person(_) => unreachable!(),
            })
            .collect();
        assert_eq!(stamps, vec![0.0, 0.0, 1.0, 2.0]);
        assert_eq!((rep.substituted_stamps, rep.time_backwards), (3, 0));
        assert_eq!(rep.substituted_odometry_stamps, 1);
    }

    #[test]
    fn robotlaser1_and_odom() {
        let rl = "ROBOTLASER1 0 -1.5 3.0 1.5 40 0.01 0 3 1 2 3 0 0.5 0.25 0.1 0.5 0.25 0.1 0 0 0 0 0 7.5 host 7.5";
        let (recs, rep) = read(&format!("{rl}\nODOM 1 2 0.3 0 0 0 8 host 8\nODOM 1 2\n"));
        assert_eq!(recs.len(), 2);
        let LogRecord::Scan(s) = &recs[0] else {
            panic!()
        };
        assert_eq!((s.ranges_m.len(), s.range_max_m, s.stamp_s), (3, 40.0, 7.5));
        let LogRecord::Odometry(o) = &recs[1] else {
            panic!()
        };
        assert_eq!((o.pose.x_m, o.stamp_s, o.line), (1.0, 8.0, 2));
        assert_eq!(rep.malformed, 1);
        assert!(
            rep.problems[0]
                .to_string()
                .starts_with("test.log:3: ODOM line has 3 fields")
        );
    }

    #[test]
    fn invalid_utf8_is_a_malformed_line() {
        let mut bytes = format!("{GOOD}\n").into_bytes();
        bytes.extend_from_slice(b"FLASER \xff\n");
        let mut r = LogReader::new(
            &bytes[..],
            "t.log".as_ref(),
            LogFormat::Carmen,
            LogOptions::default(),
        )
        .unwrap();
        assert_eq!(r.by_ref().filter_map(Result::ok).count(), 1);
        assert_eq!(r.report().malformed, 1);
    }
}
