//! The CARMEN parser (`LogReader` with `LogFormat::Carmen`) on arbitrary bytes.
#![no_main]

use grovemap_io::{LogFormat, LogOptions, LogReader};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(r) = LogReader::new(data, "fuzz.log".as_ref(), LogFormat::Carmen, LogOptions::default()) {
        for record in r {
            if record.is_err() {
                break;
            }
        }
    }
});
