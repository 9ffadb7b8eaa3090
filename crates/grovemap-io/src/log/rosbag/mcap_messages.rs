//! An MCAP bag's messages in file order, read past the records its own definitions cannot
//! link.
//!
//! `mcap::io::MessageReader` yields nothing after its first error, so a single message on a
//! channel the bag never defined (or defined twice, differently) ended the whole read and
//! the rest of a long bag was lost. [`McapMessages`] drives `mcap::sans_io::LinearReader`
//! itself and links records with `mcap::read::ChannelAccumulator` (the same checks), but a
//! record it cannot parse or link is an [`McapItem::Skipped`] message and the read goes on:
//! the linear reader has already framed the record, so the next one is found. Damage to the
//! framing itself (a bad chunk CRC, a truncated file, a failed decompression, a record
//! longer than [`MAX_BAG_RECORD_BYTES`](super::MAX_BAG_RECORD_BYTES)) is
//! [`McapItem::Damaged`], the end: past it no record boundary is known.
//!
//! What is skipped:
//! - a message whose channel was never defined, or whose definition was refused (it names a
//!   schema never defined, or does not parse);
//! - a message on a channel whose definition was later contradicted (another topic, schema,
//!   encoding or metadata under the same id), or whose schema was: from the contradiction
//!   on, which definition the messages follow is unknown;
//! - a message record that does not parse.
//!
//! Schemas and channels repeated in the summary section (after the data end record) are not
//! checked again, as in the `mcap` crate's readers.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{ErrorKind, Read};

use mcap::read::ChannelAccumulator;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// One item of [`McapMessages`].
#[derive(Debug)]
pub(crate) enum McapItem {
    /// A message linked to its channel.
    Message(mcap::Message<'static>),
    /// A message record that cannot be used; the text says why. The read goes on.
    Skipped(String),
    /// The framing is damaged or the file ends early; the text says how. Nothing follows.
    Damaged(String),
}

/// The messages of an MCAP stream (see the [module docs](self)).
pub(crate) struct McapMessages<R> {
    source: R,
    reader: LinearReader,
    channels: ChannelAccumulator<'static>,
    /// Channel ids whose definition was refused, with the reason.
    refused: BTreeMap<u16, String>,
    /// Channel ids defined twice, differently.
    contradicted_channels: BTreeSet<u16>,
    /// Schema ids defined twice, differently.
    contradicted_schemas: BTreeSet<u16>,
    /// Channel records that did not parse (their ids are unknown).
    unparsed_channels: u64,
    past_data_end: bool,
    done: bool,
}

impl<R: Read> McapMessages<R> {
    /// Messages of the MCAP bytes of `source`, read with `options` (chunks are always
    /// opened: the records inside them are needed).
    pub(crate) fn new(source: R, options: LinearReaderOptions) -> Self {
        Self {
            source,
            reader: LinearReader::new_with_options(options.with_emit_chunks(false)),
            channels: ChannelAccumulator::default(),
            refused: BTreeMap::new(),
            contradicted_channels: BTreeSet::new(),
            contradicted_schemas: BTreeSet::new(),
            unparsed_channels: 0,
            past_data_end: false,
            done: false,
        }
    }

    /// The next item, or `None` at the end of the file (after the end magic) or after a
    /// [`McapItem::Damaged`].
    pub(crate) fn next_item(&mut self) -> Option<McapItem> {
        if self.done {
            return None;
        }
        let item = self.read_item();
        if matches!(item, None | Some(McapItem::Damaged(_))) {
            self.done = true;
        }
        item
    }

    fn read_item(&mut self) -> Option<McapItem> {
        loop {
            let reader = &mut self.reader;
            // mcap 0.26.0 panics (`attempt to subtract with overflow`, linear_reader.rs:745) on
            // an uncompressed chunk whose inner record is longer than the chunk, found by the
            // fuzz smoke test. Damaged input must not abort a map run: a panic of the reader is
            // the end of the readable bag, like any other damage.
            let event = match guarded(move || reader.next_event()) {
                Err(_) => {
                    return Some(McapItem::Damaged(
                        "a chunk is damaged (the MCAP reader failed)".to_owned(),
                    ));
                }
                Ok(None) => return None,
                Ok(Some(Err(e))) => return Some(McapItem::Damaged(e.to_string())),
                Ok(Some(Ok(event))) => event,
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(need) => {
                    let read = loop {
                        match self.source.read(self.reader.insert(need)) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == ErrorKind::Interrupted => {}
                            Err(e) => return Some(McapItem::Damaged(e.to_string())),
                        }
                    };
                    self.reader.notify_read(read);
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            if opcode == op::DATA_END {
                self.past_data_end = true;
                continue;
            }
            let record = match mcap::parse_record(opcode, data) {
                Ok(record) => record,
                Err(e) if opcode == op::MESSAGE => {
                    return Some(McapItem::Skipped(format!(
                        "a message record does not parse ({e})"
                    )));
                }
                Err(_) => {
                    if opcode == op::CHANNEL && !self.past_data_end {
                        self.unparsed_channels += 1;
                    }
                    // A damaged schema record shows in the channels that name it; any other
                    // record is not needed.
                    continue;
                }
            };
            match record {
                Record::Schema { header, data } if !self.past_data_end => {
                    let id = header.id;
                    let data = std::borrow::Cow::Owned(data.into_owned());
                    if let Err(mcap::McapError::ConflictingSchemas(_)) =
                        self.channels.add_schema(header, data)
                    {
                        self.contradicted_schemas.insert(id);
                    }
                }
                Record::Channel(channel) if !self.past_data_end => {
                    let id = channel.id;
                    match self.channels.add_channel(channel) {
                        Ok(()) => {}
                        Err(mcap::McapError::ConflictingChannels(_)) => {
                            self.contradicted_channels.insert(id);
                        }
                        Err(e) => {
                            self.refused.entry(id).or_insert_with(|| e.to_string());
                        }
                    }
                }
                Record::Message { header, data } => {
                    let data = data.into_owned();
                    return Some(self.link(header, data));
                }
                _ => {}
            }
        }
    }

    /// The message with `header` linked to its channel, or why it cannot be.
    fn link(&self, header: mcap::records::MessageHeader, data: Vec<u8>) -> McapItem {
        let id = header.channel_id;
        let Some(channel) = self.channels.get(id) else {
            let why = match self.refused.get(&id) {
                Some(reason) => format!("its definition was refused: {reason}"),
                None if self.unparsed_channels > 0 => format!(
                    "which the bag never defined ({} channel record(s) before it do not parse)",
                    self.unparsed_channels
                ),
                None => "which the bag never defined".to_owned(),
            };
            return McapItem::Skipped(format!("a message on channel id {id}, {why}"));
        };
        if self.contradicted_channels.contains(&id) {
            return McapItem::Skipped(format!(
                "a message on channel id {id} ({}), which the bag defined twice, differently",
                channel.topic
            ));
        }
        if let Some(schema) = &channel.schema
            && self.contradicted_schemas.contains(&schema.id)
        {
            return McapItem::Skipped(format!(
                "a message on {} (schema id {}), a schema the bag defined twice, differently",
                channel.topic, schema.id
            ));
        }
        McapItem::Message(mcap::Message {
            channel,
            sequence: header.sequence,
            log_time: header.log_time,
            publish_time: header.publish_time,
            data: std::borrow::Cow::Owned(data),
        })
    }
}

/// `f()`, or the panic it raised.
fn guarded<T>(f: impl FnOnce() -> T) -> std::thread::Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::io::Cursor;

    use super::*;

    /// MCAP records written by hand (CRCs 0: not checked), for what a writer refuses to write.
    #[derive(Default)]
    struct Raw(Vec<u8>);

    impl Raw {
        fn record(&mut self, opcode: u8, content: &[u8]) -> &mut Self {
            self.0.push(opcode);
            self.0
                .extend_from_slice(&(content.len() as u64).to_le_bytes());
            self.0.extend_from_slice(content);
            self
        }
        fn schema(&mut self, id: u16, name: &str) -> &mut Self {
            let mut c = id.to_le_bytes().to_vec();
            c.extend(string(name));
            c.extend(string("ros2msg"));
            c.extend_from_slice(&0u32.to_le_bytes());
            self.record(op::SCHEMA, &c)
        }
        fn channel(&mut self, id: u16, schema: u16, topic: &str) -> &mut Self {
            let mut c = id.to_le_bytes().to_vec();
            c.extend_from_slice(&schema.to_le_bytes());
            c.extend(string(topic));
            c.extend(string("cdr"));
            c.extend_from_slice(&0u32.to_le_bytes());
            self.record(op::CHANNEL, &c)
        }
        fn message(&mut self, channel: u16, sequence: u32) -> &mut Self {
            let mut c = channel.to_le_bytes().to_vec();
            c.extend_from_slice(&sequence.to_le_bytes());
            c.extend_from_slice(&u64::from(sequence).to_le_bytes());
            c.extend_from_slice(&u64::from(sequence).to_le_bytes());
            c.extend_from_slice(b"data");
            self.record(op::MESSAGE, &c)
        }
        /// The records so far wrapped in one uncompressed chunk.
        fn chunked(&self) -> Raw {
            let mut c = Vec::new();
            c.extend_from_slice(&0u64.to_le_bytes());
            c.extend_from_slice(&u64::MAX.to_le_bytes());
            c.extend_from_slice(&(self.0.len() as u64).to_le_bytes());
            c.extend_from_slice(&0u32.to_le_bytes());
            c.extend(string(""));
            c.extend_from_slice(&(self.0.len() as u64).to_le_bytes());
            c.extend_from_slice(&self.0);
            let mut r = Raw::default();
            r.record(op::CHUNK, &c);
            r
        }
        /// A whole file: magic, header, these records, data end, footer, magic.
        fn file(&self) -> Vec<u8> {
            let mut f = Raw(crate::log::rosbag::MCAP_MAGIC.to_vec());
            let mut h = string("ros2");
            h.extend(string("hand"));
            f.record(op::HEADER, &h);
            f.0.extend_from_slice(&self.0);
            f.record(op::DATA_END, &0u32.to_le_bytes());
            f.record(op::FOOTER, &[0; 20]);
            f.0.extend_from_slice(crate::log::rosbag::MCAP_MAGIC);
            f.0
        }
    }

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    fn items(bytes: &[u8]) -> Vec<String> {
        let mut m = McapMessages::new(Cursor::new(bytes), LinearReaderOptions::default());
        std::iter::from_fn(|| m.next_item())
            .map(|i| match i {
                McapItem::Message(m) => format!("{}#{}", m.channel.topic, m.sequence),
                McapItem::Skipped(s) => format!("skipped: {s}"),
                McapItem::Damaged(s) => format!("damaged: {s}"),
            })
            .collect()
    }

    #[test]
    fn a_message_on_an_undefined_channel_is_skipped_and_the_read_goes_on() {
        let mut r = Raw::default();
        r.schema(1, "T").channel(1, 1, "/a").message(1, 1);
        r.message(77, 2).message(1, 3);
        let want = [
            "/a#1",
            "skipped: a message on channel id 77, which the bag never defined",
            "/a#3",
        ];
        assert_eq!(items(&r.file()), want);
        assert_eq!(items(&r.chunked().file()), want, "inside a chunk");
        // The crate's own reader ends at the orphan: the second good message is lost.
        let crate_reader: Vec<_> = mcap::io::MessageReader::new(Cursor::new(r.file())).collect();
        assert_eq!(crate_reader.len(), 2);
        assert!(crate_reader[1].is_err());
    }

    #[test]
    fn refused_and_contradicted_definitions_skip_their_messages_only() {
        let mut r = Raw::default();
        r.schema(1, "T").channel(1, 1, "/a").channel(2, 9, "/b");
        r.message(2, 1).message(1, 2);
        // Channel 1 redefined as another topic: from then on its messages are skipped.
        r.channel(1, 1, "/c").message(1, 3);
        // Schema 1 redefined: channel 3 on it is skipped too; channel 4 (no schema) is not.
        r.channel(3, 1, "/d").schema(1, "U").channel(4, 0, "/e");
        r.message(3, 4).message(4, 5);
        // A message record too short to parse.
        r.record(op::MESSAGE, b"abc").message(4, 6);
        let got = items(&r.file());
        assert_eq!(got.len(), 7, "{got:#?}");
        assert!(
            got[0].starts_with("skipped: a message on channel id 2, its definition was refused")
                && got[0].contains("/b"),
            "{}",
            got[0]
        );
        assert_eq!(got[1], "/a#2");
        assert_eq!(
            got[2],
            "skipped: a message on channel id 1 (/a), which the bag defined twice, differently"
        );
        assert_eq!(
            got[3],
            "skipped: a message on /d (schema id 1), a schema the bag defined twice, differently"
        );
        assert_eq!(got[4], "/e#5");
        assert!(
            got[5].starts_with("skipped: a message record does not parse"),
            "{}",
            got[5]
        );
        assert_eq!(got[6], "/e#6");
    }

    #[test]
    fn damaged_framing_ends_the_read_after_the_messages_before_it() {
        let mut r = Raw::default();
        r.schema(1, "T")
            .channel(1, 1, "/a")
            .message(1, 1)
            .message(1, 2);
        let file = r.file();
        let cut = &file[..file.len() - 40];
        let got = items(cut);
        assert_eq!(got[..2], ["/a#1", "/a#2"]);
        assert_eq!(got.len(), 3, "{got:?}");
        assert!(got[2].starts_with("damaged: "), "{got:?}");
    }

    #[test]
    fn a_bag_without_problems_reads_like_the_crates_reader() {
        for compression in [None, Some(mcap::Compression::Zstd)] {
            let mut w = mcap::WriteOptions::new()
                .use_chunks(true)
                .chunk_size(Some(64))
                .compression(compression)
                .create(Cursor::new(Vec::new()))
                .unwrap();
            let s = w.add_schema("T", "ros2msg", b"x").unwrap();
            let a = w.add_channel(s, "/a", "cdr", &BTreeMap::new()).unwrap();
            let b = w.add_channel(0, "/b", "cdr", &BTreeMap::new()).unwrap();
            for i in 0..20u32 {
                let header = mcap::records::MessageHeader {
                    channel_id: if i % 3 == 0 { b } else { a },
                    sequence: i,
                    log_time: u64::from(i),
                    publish_time: u64::from(i),
                };
                w.write_to_known_channel(&header, &[i as u8; 9]).unwrap();
            }
            w.finish().unwrap();
            let bytes = w.into_inner().into_inner();
            let want: Vec<_> = mcap::io::MessageReader::new(Cursor::new(&bytes))
                .map(Result::unwrap)
                .collect();
            let mut m = McapMessages::new(Cursor::new(&bytes), LinearReaderOptions::default());
            let got: Vec<_> = std::iter::from_fn(|| m.next_item())
                .map(|i| match i {
                    McapItem::Message(m) => m,
                    other => panic!("{other:?}"),
                })
                .collect();
            assert_eq!(got, want);
        }
    }
}
