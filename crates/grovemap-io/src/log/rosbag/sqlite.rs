//! The sqlite3 storage of ROS 2 bags (`.db3`): the `topics` and `messages` tables, read
//! through `rusqlite` (SQLite built from source, opened read-only), message by message in
//! time order.
//!
//! Each file is opened with `SQLITE_OPEN_READ_ONLY`. Its `topics` table gives each topic id a
//! name, a type and a serialization format. The message order is taken once per file by a
//! scan of the `messages` table's `id` and `timestamp` columns (8 + 8 bytes per message kept
//! in memory: a million messages cost 16 MB), sorted by `(timestamp, id)`: the order rosbag2
//! plays a bag in, and for a bag recorded in time order the order of the MCAP file written
//! from the same messages. Each message's `topic_id` and `data` are then fetched by its id.
//! The scan reads the table itself, not the `timestamp_idx` index, so a damaged file yields
//! the messages before the damage (and a problem naming the file) rather than nothing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rusqlite::{Connection, OpenFlags};

use super::bagdir::Metadata;
use crate::error::{Error, Result};

/// One topic of a `.db3` file's `topics` table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Topic {
    pub(crate) name: String,
    pub(crate) type_name: String,
    pub(crate) serialization_format: String,
}

/// What the next step of a [`Db3Messages`] gives.
#[derive(Debug)]
pub(crate) enum Db3Step {
    /// A message.
    Message {
        topic: Arc<Topic>,
        log_time_ns: u64,
        data: Vec<u8>,
    },
    /// A message that could not be read (counted as one message), or damage after the last
    /// readable message of a file (not a message).
    Problem { message: String, is_message: bool },
    /// No more messages.
    End,
}

/// One open `.db3` file.
struct Db3File {
    path: PathBuf,
    conn: Connection,
    topics: BTreeMap<i64, Arc<Topic>>,
    /// Message ids in `(timestamp, id)` order, with their timestamps.
    order: Vec<(i64, i64)>,
    next: usize,
    /// Damage found by the order scan, reported after the last readable message.
    damage: Option<String>,
    size_bytes: u64,
}

/// The messages of a sqlite3 bag's files, in order.
pub(crate) struct Db3Messages {
    files: std::vec::IntoIter<PathBuf>,
    current: Option<Db3File>,
    wanted_topic: Option<String>,
    metadata: Option<Metadata>,
    bytes_done: u64,
}

impl std::fmt::Debug for Db3Messages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Db3Messages")
            .field("current", &self.current.as_ref().map(|c| &c.path))
            .finish_non_exhaustive()
    }
}

fn storage_error(path: &Path, message: impl Into<String>) -> Error {
    Error::BagStorage {
        message: message.into(),
        path: path.to_path_buf(),
    }
}

/// SQLite's message, with a hint for the two errors a user meets.
fn sqlite_message(e: &rusqlite::Error) -> String {
    let text = e.to_string();
    match e.sqlite_error_code() {
        Some(rusqlite::ErrorCode::NotADatabase) => {
            format!("not an SQLite database, so not a rosbag2 .db3 file ({text})")
        }
        Some(rusqlite::ErrorCode::DatabaseCorrupt) => {
            format!("{text} (the file is truncated or damaged)")
        }
        _ => text,
    }
}

impl Db3File {
    /// Opens one file and reads its topics and message order.
    fn open(path: &Path) -> Result<Self> {
        let size_bytes = std::fs::metadata(path)
            .map_err(|source| Error::Io {
                action: "opening",
                source,
                path: path.to_path_buf(),
            })?
            .len();
        let fail = |e: rusqlite::Error| storage_error(path, sqlite_message(&e));
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(fail)?;
        // A truncated file is shorter than its header says; SQLite refuses it whole unless
        // `writable_schema` is on, and then reads the pages that are there (and reports
        // "malformed" where a page is missing). Nothing can be written: the connection is
        // read-only, and `query_only` says so twice.
        conn.execute_batch("PRAGMA query_only = ON; PRAGMA writable_schema = ON;")
            .map_err(fail)?;
        // SQLite reads the header lazily: a file that is not a database fails here.
        let in_schema = |e: rusqlite::Error| {
            storage_error(path, format!("reading the schema: {}", sqlite_message(&e)))
        };
        let mut tables: Vec<String> = Vec::new();
        {
            let mut stmt = conn
                .prepare("SELECT name FROM sqlite_master WHERE type = 'table'")
                .map_err(in_schema)?;
            let rows = stmt
                .query_map([], |r| r.get::<_, String>(0))
                .map_err(in_schema)?;
            for r in rows {
                tables.push(r.map_err(in_schema)?);
            }
        }
        let missing: Vec<&str> = ["topics", "messages"]
            .into_iter()
            .filter(|t| !tables.iter().any(|x| x == t))
            .collect();
        if !missing.is_empty() {
            return Err(storage_error(
                path,
                format!(
                    "not a rosbag2 .db3 file: no {} table (tables: {})",
                    missing.join(" or "),
                    if tables.is_empty() {
                        "none".to_owned()
                    } else {
                        tables.join(", ")
                    }
                ),
            ));
        }
        let mut topics = BTreeMap::new();
        {
            let mut stmt = conn
                .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
                .map_err(|e| {
                    storage_error(
                        path,
                        format!("the topics table is not rosbag2's: {}", sqlite_message(&e)),
                    )
                })?;
            let rows = stmt
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        Topic {
                            name: r.get(1)?,
                            type_name: r.get(2)?,
                            serialization_format: r.get(3)?,
                        },
                    ))
                })
                .map_err(fail)?;
            for r in rows {
                let (id, t) = r.map_err(|e| {
                    storage_error(
                        path,
                        format!("reading the topics table: {}", sqlite_message(&e)),
                    )
                })?;
                topics.insert(id, Arc::new(t));
            }
        }
        let mut order = Vec::new();
        let mut damage = None;
        // Rows whose id or timestamp is not an integer: skipped one by one (a bad value in a
        // row is not a damaged table; the rows after it are read).
        let (mut bad_rows, mut first_bad) = (0u64, String::new());
        {
            let mut stmt = conn
                .prepare("SELECT id, timestamp FROM messages NOT INDEXED")
                .map_err(|e| {
                    storage_error(
                        path,
                        format!(
                            "the messages table is not rosbag2's: {}",
                            sqlite_message(&e)
                        ),
                    )
                })?;
            let mut rows = stmt.query([]).map_err(fail)?;
            loop {
                match rows.next() {
                    Ok(Some(row)) => match row.get(1).and_then(|t| Ok((t, row.get(0)?))) {
                        Ok(p) => order.push(p),
                        Err(e) => {
                            if bad_rows == 0 {
                                first_bad = sqlite_message(&e);
                            }
                            bad_rows += 1;
                        }
                    },
                    Ok(None) => break,
                    Err(e) if order.is_empty() => {
                        return Err(storage_error(
                            path,
                            format!("reading the messages table: {}", sqlite_message(&e)),
                        ));
                    }
                    Err(e) => {
                        damage = Some(format!(
                            "{}: the messages table is damaged after {} readable messages: {}",
                            path.display(),
                            order.len(),
                            sqlite_message(&e)
                        ));
                        break;
                    }
                }
            }
        }
        if bad_rows > 0 {
            let bad = format!(
                "{}: {bad_rows} messages whose id or timestamp is not an integer were skipped \
                 (the first: {first_bad})",
                path.display()
            );
            damage = Some(match damage {
                Some(d) => format!("{bad}; {d}"),
                None => bad,
            });
        }
        order.sort_unstable();
        Ok(Self {
            path: path.to_path_buf(),
            conn,
            topics,
            order,
            next: 0,
            damage,
            size_bytes,
        })
    }

    /// The next message of this file, or `None` at its end.
    fn step(&mut self) -> Option<Db3Step> {
        let Some(&(timestamp, id)) = self.order.get(self.next) else {
            return self.damage.take().map(|message| Db3Step::Problem {
                message,
                is_message: false,
            });
        };
        self.next += 1;
        let problem = |message: String| Db3Step::Problem {
            message,
            is_message: true,
        };
        let row = self
            .conn
            .prepare_cached("SELECT topic_id, data FROM messages WHERE id = ?1")
            .and_then(|mut stmt| {
                stmt.query_row([id], |r| {
                    let topic_id: i64 = r.get(0)?;
                    let data = r.get_ref(1)?.as_bytes().map(<[u8]>::to_vec);
                    Ok((topic_id, data))
                })
            });
        Some(match row {
            Err(e) => problem(format!(
                "{}: message id {id}: {}",
                self.path.display(),
                sqlite_message(&e)
            )),
            Ok((_, Err(_))) => problem(format!(
                "{}: message id {id}: the data is not a blob",
                self.path.display()
            )),
            Ok((topic_id, Ok(data))) => match self.topics.get(&topic_id) {
                None => problem(format!(
                    "{}: message id {id} is on topic id {topic_id}, which is not in the topics \
                     table",
                    self.path.display()
                )),
                Some(topic) => Db3Step::Message {
                    topic: Arc::clone(topic),
                    log_time_ns: u64::try_from(timestamp).unwrap_or(0),
                    data,
                },
            },
        })
    }

    /// Messages read of this file, as a fraction of its size in bytes.
    fn bytes_read(&self) -> u64 {
        if self.order.is_empty() {
            return self.size_bytes;
        }
        (self.size_bytes as f64 * self.next as f64 / self.order.len() as f64) as u64
    }
}

impl Db3Messages {
    /// Opens the first file of a bag; the others are opened when their turn comes.
    ///
    /// Errors: the first file cannot be opened or is not a rosbag2 database; the chosen topic
    /// is not in it; the metadata's serialization formats disagree with it.
    pub(crate) fn open(
        files: Vec<PathBuf>,
        metadata: Option<Metadata>,
        wanted_topic: Option<String>,
    ) -> Result<Self> {
        let mut s = Self {
            files: files.into_iter(),
            current: None,
            wanted_topic,
            metadata,
            bytes_done: 0,
        };
        s.open_next()?;
        Ok(s)
    }

    /// Opens the next file; `false` when there is none.
    fn open_next(&mut self) -> Result<bool> {
        if let Some(done) = self.current.take() {
            self.bytes_done += done.size_bytes;
        }
        let Some(path) = self.files.next() else {
            return Ok(false);
        };
        let file = Db3File::open(&path)?;
        self.check(&file)?;
        self.current = Some(file);
        Ok(true)
    }

    /// The checks a file's topics table allows before any message is read.
    fn check(&self, file: &Db3File) -> Result<()> {
        if let Some(m) = &self.metadata {
            for mt in &m.topics {
                let Some(t) = file.topics.values().find(|t| t.name == mt.name) else {
                    continue;
                };
                if !mt.serialization_format.is_empty()
                    && mt.serialization_format != t.serialization_format
                {
                    return Err(storage_error(
                        &file.path,
                        format!(
                            "topic {}: metadata.yaml gives serialization_format {:?}, the topics \
                             table {:?}",
                            t.name, mt.serialization_format, t.serialization_format
                        ),
                    ));
                }
            }
        }
        if let Some(want) = &self.wanted_topic
            && !file
                .topics
                .values()
                .any(|t| super::names_topic(want, &t.name))
        {
            let seen: Vec<String> = file
                .topics
                .values()
                .map(|t| format!("{} ({})", t.name, t.type_name))
                .collect();
            return Err(Error::Bag {
                topic: want.clone(),
                message: format!(
                    "no such topic; topics in the bag: {}",
                    if seen.is_empty() {
                        "none".to_owned()
                    } else {
                        seen.join(", ")
                    }
                ),
                path: file.path.clone(),
            });
        }
        Ok(())
    }

    /// The next message, problem or the end.
    ///
    /// Errors: a later file of a split bag cannot be opened.
    pub(crate) fn step(&mut self) -> Result<Db3Step> {
        loop {
            let Some(file) = &mut self.current else {
                return Ok(Db3Step::End);
            };
            if let Some(step) = file.step() {
                return Ok(step);
            }
            if !self.open_next()? {
                return Ok(Db3Step::End);
            }
        }
    }

    /// Approximate bytes read so far: whole files done, and the current file in proportion
    /// to its messages read.
    pub(crate) fn bytes_read(&self) -> u64 {
        self.bytes_done + self.current.as_ref().map_or(0, Db3File::bytes_read)
    }
}
