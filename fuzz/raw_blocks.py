#!/usr/bin/env python3
"""Rewrites a vlf field file (format 2) so that every subfield's zstd frame
holds raw (stored) blocks: the same field, loaded the same way, but a fuzzer's
byte changes land in the subfield encoding itself (run-length counts, depths,
primitive palette, element links, specular radiance) rather than in compressed
bits that seldom decompress. The trailer's length and CRC-32 are stamped again.

    raw_blocks.py IN.vlf OUT.vlf      (needs the zstd command)
"""
import struct
import subprocess
import sys
import zlib


def raw_frame(data: bytes) -> bytes:
    # Magic; descriptor: single segment, 4-byte content size; raw blocks of
    # at most 128 KiB, the last one flagged.
    out = struct.pack("<IBI", 0xFD2FB528, 0xA0, len(data))
    chunks = [data[i:i + (1 << 17)] for i in range(0, len(data), 1 << 17)] or [b""]
    for i, c in enumerate(chunks):
        last = 1 if i == len(chunks) - 1 else 0
        out += (last | (0 << 1) | (len(c) << 3)).to_bytes(3, "little") + c
    return out


def main(src: str, dst: str) -> None:
    b = open(src, "rb").read()
    assert b[:8] == b"VLFFIELD" and struct.unpack_from("<I", b, 8)[0] == 2, "not a format-2 field"
    body = b[:-16]
    at = 16
    out = bytearray(body[:at])

    def u32():
        nonlocal at
        v = struct.unpack_from("<I", body, at)[0]
        out.extend(body[at:at + 4])
        at += 4
        return v

    def copy(n):
        nonlocal at
        out.extend(body[at:at + n])
        at += n

    copy(u32())  # JSON header
    copy(40 * u32())  # materials
    for _ in range(u32()):  # primitives
        copy(8)
        kind = u32()
        copy({0: 16, 1: 36, 2: 72}[kind])
    for _ in range(u32()):  # views
        copy(u32() + 60)
    for _ in range(u32()):  # subfields
        copy(20)
        size = struct.unpack_from("<I", body, at)[0]
        at += 4
        blob = body[at:at + size]
        at += size
        raw = subprocess.run(["zstd", "-d", "-c", "-q"], input=blob, stdout=subprocess.PIPE, check=True).stdout
        frame = raw_frame(raw)
        out.extend(struct.pack("<I", len(frame)))
        out.extend(frame)
    out.extend(body[at:])  # elements
    out.extend(struct.pack("<QI", len(out), zlib.crc32(out)) + b"VEND")
    open(dst, "wb").write(out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
