//! The hand-written CDR decoders (LaserScan, Odometry, TFMessage) on arbitrary bytes.
#![no_main]

use grovemap_io::rosbag::{decode_laser_scan, decode_odometry, decode_tf_message};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(scan) = decode_laser_scan(data) {
        // A decoded sequence never claims more elements than the message has bytes.
        assert!(scan.ranges_m.len() * 4 <= data.len());
    }
    let _ = decode_odometry(data);
    let _ = decode_tf_message(data);
});
