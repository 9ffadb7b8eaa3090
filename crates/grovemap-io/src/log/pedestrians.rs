//! Pedestrian trajectories: ETH/UCY `obsmat.txt` and the Edinburgh Informatics Forum CSV.

use std::path::Path;

use grovemap::{Observation, Tag};

use super::{
    FrameRate, LineResult, LogOptions, LogRecord, LogReport, PersonRecord, Problem, check_time,
    coordinate, number, show,
};

/// Frame rate of `eth_univ` (`seq_eth`) annotations' frame numbers, Hz.
const ETH_UNIV_HZ: f64 = 15.0;
/// Frame rate of the other ETH/UCY sequences, Hz.
const ETH_UCY_HZ: f64 = 25.0;
/// Approximate capture rate of the Edinburgh Forum camera, Hz.
const EDINBURGH_HZ: f64 = 9.0;

/// Which layout the file has, known from its first data line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    Unknown,
    Obsmat,
    Edinburgh,
}

/// Parser state: the layout, frame rates and the last time seen.
#[derive(Debug)]
pub(crate) struct PedestrianParser {
    layout: Layout,
    obsmat_hz: FrameRate,
    edinburgh_hz: FrameRate,
    last_time_s: Option<f64>,
}

impl PedestrianParser {
    pub(crate) fn new(options: &LogOptions, path: &Path) -> Self {
        let folder = path
            .parent()
            .and_then(|p| p.file_name())
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        let default = if folder == "eth_univ" || folder == "seq_eth" {
            FrameRate {
                hz: ETH_UNIV_HZ,
                rule: "the ETH/UCY default for a file in an eth_univ or seq_eth folder",
            }
        } else {
            FrameRate {
                hz: ETH_UCY_HZ,
                rule: "the ETH/UCY default for a file outside an eth_univ or seq_eth folder",
            }
        };
        let given = options
            .frame_rate_hz
            .map(|hz| FrameRate { hz, rule: "given" });
        Self {
            layout: Layout::Unknown,
            obsmat_hz: given.unwrap_or(default),
            edinburgh_hz: given.unwrap_or(FrameRate {
                hz: EDINBURGH_HZ,
                rule: "the Edinburgh Forum default",
            }),
            last_time_s: None,
        }
    }

    pub(crate) fn parse_line(
        &mut self,
        line: u64,
        text: &str,
        report: &mut LogReport,
    ) -> LineResult {
        let s = text.trim();
        if s.is_empty() || s.starts_with('#') || s.starts_with('%') {
            return Ok(None);
        }
        if self.layout == Layout::Unknown {
            if s.to_ascii_lowercase().starts_with("track_id,") {
                self.layout = Layout::Edinburgh;
                return Ok(None); // the header
            }
            self.layout = if s.contains(',') {
                Layout::Edinburgh
            } else {
                Layout::Obsmat
            };
        }
        let (frame, id, x, y, hz) = match self.layout {
            Layout::Edinburgh => {
                let f: Vec<&str> = s.split(',').map(str::trim).collect();
                if f.len() != 6 {
                    return Err(Problem::malformed(format!(
                        "expected 6 fields (track_id,frame,x_px,y_px,x_m,y_m), found {}",
                        f.len()
                    )));
                }
                (
                    number(f[1], "frame")?,
                    number(f[0], "track_id")?,
                    coordinate(f[4], "x_m")?,
                    -coordinate(f[5], "y_m")?,
                    self.edinburgh_hz,
                )
            }
            Layout::Obsmat | Layout::Unknown => {
                let f: Vec<&str> = s.split_whitespace().collect();
                if f.len() != 8 {
                    return Err(Problem::malformed(format!(
                        "expected 8 fields (frame id pos_x pos_z pos_y v_x v_z v_y), found {}",
                        f.len()
                    )));
                }
                (
                    number(f[0], "frame")?,
                    number(f[1], "pedestrian id")?,
                    coordinate(f[2], "pos_x")?,
                    coordinate(f[4], "pos_y")?,
                    self.obsmat_hz,
                )
            }
        };
        if id < 0.0 || id.fract() != 0.0 || id > u64::MAX as f64 {
            return Err(Problem::malformed(format!(
                "the person id {} is not a non-negative integer",
                show(id)
            )));
        }
        let person_id = id as u64;
        report.frame_rate = Some(hz);
        let time_s = check_time(frame / hz.hz, "the frame number")?;
        if let Some(last) = self.last_time_s
            && time_s < last
        {
            report.people_time_backwards += 1;
        }
        self.last_time_s = Some(time_s);
        Ok(Some(LogRecord::Person(PersonRecord {
            line,
            person_id,
            observation: Observation::new(x, y, time_s).with_tag(Tag((person_id % 65536) as u16)),
        })))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::{LogFormat, LogOptions, LogReader, LogRecord, LogReport};
    use grovemap::Tag;

    fn read(text: &str, path: &str) -> (Vec<LogRecord>, LogReport) {
        let mut r = LogReader::new(
            text.as_bytes(),
            path.as_ref(),
            LogFormat::Pedestrians,
            LogOptions::default(),
        )
        .unwrap();
        let recs = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
        (recs, r.report().clone())
    }

    fn person(r: &LogRecord) -> super::PersonRecord {
        match r {
            LogRecord::Person(p) => *p,
            _ => panic!("not a person"),
        }
    }

    #[test]
    fn obsmat_rows() {
        let text = "   7.8000000e+02   1.0000000e+00   8.4568443e+00   0.0000000e+00   3.5880664e+00   1.6717144e+00   0.0000000e+00   1.7629183e-01\n\
                    786 65537 9.1 0 3.6 1.6 0 0.3\n\
                    792 2 9.1 0 3.6\n\
                    798 2.5 9.1 0 3.6 1.6 0 0.3\n\
                    804 3 9.1 0 abc 1.6 0 0.3\n";
        let (recs, rep) = read(text, "data/eth_univ/obsmat.txt");
        assert_eq!(recs.len(), 2);
        let p = person(&recs[0]);
        assert_eq!((p.line, p.person_id), (1, 1));
        assert!((p.observation.time_s - 52.0).abs() < 1e-12); // 780 / 15
        assert_eq!(p.observation.position.y, 3.5880664);
        let q = person(&recs[1]);
        assert_eq!(q.observation.tag, Tag(1)); // 65537 mod 65536
        assert_eq!(rep.malformed, 3);
        let msgs: Vec<String> = rep.problems.iter().map(ToString::to_string).collect();
        assert!(
            msgs[0].starts_with("data/eth_univ/obsmat.txt:3: expected 8 fields"),
            "{}",
            msgs[0]
        );
        assert!(msgs[1].contains(":4: the person id 2.5"), "{}", msgs[1]);
        assert!(msgs[2].contains(":5: pos_y is not a number"), "{}", msgs[2]);
        let (recs, _) = read("780 1 0 0 0 0 0 0\n", "eth_hotel/obsmat.txt");
        assert!((person(&recs[0]).observation.time_s - 31.2).abs() < 1e-12); // 780 / 25
    }

    #[test]
    fn edinburgh_rows() {
        let text = "track_id,frame,x_px,y_px,x_m,y_m\n1,4471,601,23,14.8447,0.5681\n2,900,1,1,0.1,0.2\n3,900,1\n";
        let (recs, rep) = read(text, "tracks.csv");
        assert_eq!(recs.len(), 2);
        let p = person(&recs[0]);
        assert_eq!((p.line, p.observation.position.y), (2, -0.5681));
        assert!((p.observation.time_s - 4471.0 / 9.0).abs() < 1e-9);
        assert_eq!((rep.people_time_backwards, rep.malformed), (1, 1));
        assert!(
            rep.problems[0]
                .to_string()
                .starts_with("tracks.csv:4: expected 6 fields")
        );
    }
}

/// The people of a pedestrian file grouped by frame: each frame's observations (the people
/// seen at one time) are one sampling period of the paper's Algorithm 1, whatever the file's
/// order (the Edinburgh Forum file is sorted by track, so one frame's rows are far apart).
/// Collect the [`PersonRecord`]s, then offer [`PeopleByFrame::into_frames`] to the store in
/// time order; offering row by row would make each person's row a period of its own.
///
/// Memory: every row is held until the end (16 bytes of key per frame, 32 per row).
///
/// ```
/// use grovemap::{Observation, ObservationStore};
/// use grovemap_io::{PeopleByFrame, PersonRecord};
/// let rows = [(2.0, 1.0), (1.0, 3.0), (2.0, 4.0)]; // (time, x), out of time order
/// let mut frames = PeopleByFrame::default();
/// for (i, &(t, x)) in rows.iter().enumerate() {
///     frames.push(&PersonRecord {
///         line: i as u64 + 1,
///         person_id: i as u64,
///         observation: Observation::new(x, 0.0, t),
///     });
/// }
/// let mut store = ObservationStore::builder().quota(100).seed(1).build()?;
/// let sizes: Vec<(f64, usize)> = frames
///     .into_frames()
///     .map(|(t, people)| {
///         store.insert_batch(&people);
///         (t, people.len())
///     })
///     .collect();
/// assert_eq!(sizes, [(1.0, 1), (2.0, 2)]);
/// assert_eq!(store.periods(), 2);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Default)]
pub struct PeopleByFrame {
    frames: std::collections::BTreeMap<FrameTime, Vec<Observation>>,
}

/// A frame time ordered by `f64::total_cmp` (the readers give finite times).
#[derive(Debug, Clone, Copy)]
struct FrameTime(f64);

impl PartialEq for FrameTime {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}
impl Eq for FrameTime {}
impl PartialOrd for FrameTime {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for FrameTime {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

impl PeopleByFrame {
    /// Adds one row to its frame (the frame of its observation's time).
    pub fn push(&mut self, person: &PersonRecord) {
        self.frames
            .entry(FrameTime(person.observation.time_s))
            .or_default()
            .push(person.observation);
    }

    /// The frames held.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// Whether no row was added.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Each frame's time, s, and its observations (in the order their rows came), in time
    /// order.
    pub fn into_frames(self) -> impl Iterator<Item = (f64, Vec<Observation>)> {
        self.frames.into_iter().map(|(t, people)| (t.0, people))
    }
}
