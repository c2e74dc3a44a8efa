#!/bin/bash
# Instructions one default frame costs, counted by valgrind (callgrind) on
# one thread: (the count of a run of F frames less a run of 1) / (F - 1), so
# the field's load drops out. Deterministic to about 3% where timings on a
# shared 2-core machine are not (docs/performance.md).
#
#     scripts/frame_instructions.sh VLF_BINARY FIELD.vlf [FRAMES] [vlf render options...]
set -euo pipefail
bin=$1
field=$2
frames=${3:-4}
shift $(($# < 3 ? $# : 3))
out=$(mktemp --suffix=.png)
trap 'rm -f "$out"' EXIT
count() {
    valgrind --tool=callgrind --callgrind-out-file=/dev/null "$@" 2>&1 >/dev/null |
        awk '/Collected/ {print $4}'
}
one=$(count "$bin" render "$field" -o "$out" --stats --frames 1 --threads 1 "$@")
many=$(count "$bin" render "$field" -o "$out" --stats --frames "$frames" --threads 1 "$@")
python3 -c "print('$(basename "$field") $*: %.1f M instructions a frame' % (($many - $one) / ($frames - 1) / 1e6))"
