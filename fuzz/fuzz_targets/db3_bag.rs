//! The sqlite3 bag reader (`LogReader::open` on a `.db3`) on arbitrary CDR payloads: the input
//! is cut into messages (`kind: u8, len: u16 LE, bytes`) on `/scan` (LaserScan), `/odom`
//! (Odometry), `/tf` and `/tf_static` (TFMessage) or a topic id missing from the `topics`
//! table, written into a rosbag2 database, and read back through the whole bag path (message
//! order, decoding, pose interpolation, problems). SQLite on arbitrary file bytes is SQLite's
//! own business and is not fuzzed here.
#![no_main]

use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

use grovemap_io::{LogFormat, LogOptions, LogReader};
use libfuzzer_sys::fuzz_target;
use rusqlite::Connection;

/// The database, created once per process, and its path.
fn db() -> &'static Mutex<(Connection, PathBuf)> {
    static DB: OnceLock<Mutex<(Connection, PathBuf)>> = OnceLock::new();
    DB.get_or_init(|| {
        let path = std::env::temp_dir().join(format!("grovemap-fuzz-{}.db3", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let c = Connection::open(&path).unwrap();
        c.execute_batch("PRAGMA journal_mode = OFF; PRAGMA synchronous = OFF;")
            .unwrap();
        c.execute_batch(grovemap_io::rosbag::DB3_SCHEMA).unwrap();
        c.execute_batch(
            "INSERT INTO topics VALUES (1, '/scan', 'sensor_msgs/msg/LaserScan', 'cdr', '');
             INSERT INTO topics VALUES (2, '/odom', 'nav_msgs/msg/Odometry', 'cdr', '');
             INSERT INTO topics VALUES (3, '/tf', 'tf2_msgs/msg/TFMessage', 'cdr', '');
             INSERT INTO topics VALUES (4, '/tf_static', 'tf2_msgs/msg/TFMessage', 'cdr', '');",
        )
        .unwrap();
        Mutex::new((c, path))
    })
}

fuzz_target!(|data: &[u8]| {
    let guard = db().lock().unwrap();
    let (conn, path) = &*guard;
    conn.execute("DELETE FROM messages", []).unwrap();
    let mut rest = data;
    let mut t_ns: i64 = 1_000_000_000;
    conn.execute_batch("BEGIN").unwrap();
    while let [kind, lo, hi, tail @ ..] = rest {
        let n = (usize::from(*lo) | usize::from(*hi) << 8).min(tail.len());
        let (payload, next) = tail.split_at(n);
        // Low 3 bits: the topic (5..7: an id the topics table lacks); the rest: time steps
        // forward (or back, for 31) in milliseconds.
        let topic = i64::from(kind & 7) + 1;
        let step = i64::from(kind >> 3);
        t_ns += if step == 31 { -5_000_000 } else { step * 1_000_000 };
        conn.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
            rusqlite::params![topic, t_ns, payload],
        )
        .unwrap();
        rest = next;
    }
    conn.execute_batch("COMMIT").unwrap();
    let reader = LogReader::open(path, Some(LogFormat::Db3), LogOptions::default()).unwrap();
    for record in reader.take(100_000) {
        if record.is_err() {
            break;
        }
    }
});
