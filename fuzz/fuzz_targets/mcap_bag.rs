//! The MCAP bag reader (`LogReader` with `LogFormat::Mcap`) on arbitrary bytes.
#![no_main]

use grovemap_io::{LogFormat, LogOptions, LogReader};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(r) = LogReader::new(data, "fuzz.mcap".as_ref(), LogFormat::Mcap, LogOptions::default()) {
        for record in r.take(10_000) {
            if record.is_err() {
                break;
            }
        }
    }
});
