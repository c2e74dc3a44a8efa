#!/bin/bash
# Frame time of two or more vlf binaries on the same fields, alternated
# round by round in one run (so a slow minute on this shared machine slows
# them all), best of ROUNDS kept per binary and field; prints each best and
# each binary's ratio to the first one's.
#
#     scripts/engine_ab.sh ROUNDS "FIELD..." BIN_A BIN_B [BIN...]
#
# Environment: THREADS (default 2), FRAMES per `vlf render --stats` run
# (default 15), EXTRA (more render options, e.g. "--aperture 0").
# A baseline binary from an earlier commit:
#     git worktree add /tmp/base COMMIT && (cd /tmp/base && cargo build --release)
set -euo pipefail
rounds=$1
fields=$2
shift 2
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for r in $(seq "$rounds"); do
    for f in $fields; do
        for b in "$@"; do
            # shellcheck disable=SC2086
            ms=$("$b" render "$f" -o "$out/frame.png" --stats --frames "${FRAMES:-15}" \
                --threads "${THREADS:-2}" ${EXTRA:-} 2>&1 | sed -n 's/^frame: \([0-9.]*\) ms.*/\1/p')
            echo "$ms" >>"$out/$(basename "$f").$(echo "$b" | md5sum | cut -c1-8)"
        done
    done
done
for f in $fields; do
    first=""
    for b in "$@"; do
        best=$(sort -n "$out/$(basename "$f").$(echo "$b" | md5sum | cut -c1-8)" | head -1)
        first=${first:-$best}
        awk -v f="$(basename "$f")" -v b="$b" -v t="$best" -v a="$first" \
            'BEGIN { printf "%s %s best %.2f ms, %.3f of the first\n", f, b, t, t / a }'
    done
done
