//! Crafting a field file's bytes in the tests that damage them.

// Each test crate compiles these helpers and uses only some of them.
#![allow(dead_code)]

/// Rewrites the trailer (length and CRC-32) of a field's bytes, so that a
/// change to them is read as the file's content, not as damage to it.
pub fn restamp(mut b: Vec<u8>) -> Vec<u8> {
    let n = b.len() - 16;
    b[n..n + 8].copy_from_slice(&(n as u64).to_le_bytes());
    let crc = crc32fast::hash(&b[..n]);
    b[n + 8..n + 12].copy_from_slice(&crc.to_le_bytes());
    b
}
