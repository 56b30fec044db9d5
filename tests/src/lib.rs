//! Helpers shared by the cross-process tests and the `bus-peer` helper process.

use rowpilot_msgs::topics::{IMAGE_QOS, Qos, Topic};
use rowpilot_msgs::{ImageHeader, WireType};

/// The test frame size: a PlayStation Eye frame, 640×480 RGB.
pub const WIDTH: u32 = 640;
/// Height of the test frames.
pub const HEIGHT: u32 = 480;

/// A topic for test frames with a deeper queue than the camera's.
pub const TEST_FRAMES: Topic = Topic {
    name: "test/frames",
    type_name: ImageHeader::TYPE_NAME,
    qos: Qos {
        buffer: 8,
        ..IMAGE_QOS
    },
};

/// Fills a frame with a pattern that depends on its sequence number.
pub fn fill_frame(seq: u64, px: &mut [u8]) {
    let mut x = seq.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    for chunk in px.chunks_mut(8) {
        // xorshift64: cheap, and every byte depends on seq.
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let b = x.to_le_bytes();
        chunk.copy_from_slice(&b[..chunk.len()]);
    }
}

/// FNV-1a 64 checksum.
pub fn checksum(px: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in px {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}
