#!/usr/bin/env bash
# Coverage-guided fuzzing of vlf's readers with cargo-fuzz (libFuzzer).
#
#   scripts/fuzz.sh install             install cargo-fuzz (once)
#   scripts/fuzz.sh seeds               rebuild the seed corpora in fuzz/corpus/
#   scripts/fuzz.sh build               build the four targets
#   scripts/fuzz.sh run TARGET SECONDS  fuzz TARGET for SECONDS (one process, niced)
#   scripts/fuzz.sh repro TARGET FILE   run TARGET once on FILE (a crash to debug)
#
# seeds: VLF=path uses that vlf binary for the fields (default: cargo build
# --release), VLF_SHARED the shared folder (default ../shared), FUZZ_CORPUS
# another folder than fuzz/corpus (run always uses fuzz/corpus/TARGET).
# Targets: mitsuba_xml, obj, ply, field_file. cargo-fuzz needs a nightly
# compiler (it passes -Z flags for the sanitizer and the coverage
# instrumentation); RUSTC_BOOTSTRAP=1 lets the stable compiler accept them.
# See docs/reliability.md, section "Fuzzing".
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
export RUSTC_BOOTSTRAP=1
# One core per fuzzer: the field reader and the renderer use rayon.
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
targets="mitsuba_xml obj ply field_file"
corpus=${FUZZ_CORPUS:-fuzz/corpus}
shared=${VLF_SHARED:-$root/../shared}

# Every string literal of tests/mitsuba.rs that holds XML, as a scene file.
xml_from_tests() {
    python3 - "$1" <<'PY'
import re, sys, hashlib, pathlib
out = pathlib.Path(sys.argv[1])
src = pathlib.Path("tests/mitsuba.rs").read_text()
for lit in re.findall(r'"((?:[^"\\]|\\.)*)"', src, re.S):
    if "<" not in lit or "=" not in lit:
        continue
    text = lit.replace('\\"', '"').replace("\\n", "\n").replace("\\\n", "\n").replace("\\\\", "\\")
    if not text.lstrip().startswith("<scene"):
        text = '<scene version="3.0.0">\n' + text + "\n</scene>\n"
    name = hashlib.sha1(text.encode()).hexdigest()[:16]
    (out / f"test_{name}.xml").write_text(text)
PY
}

# Copies the files (those that exist, under 100 kB) into the corpus of target $1.
put() {
    local target=$1
    shift
    for f in "$@"; do
        if [ -f "$f" ] && [ "$(stat -c %s "$f")" -lt 100000 ]; then
            cp -f "$f" "$corpus/$target/"
        fi
    done
}

seeds() {
    rm -rf "$corpus"
    for t in $targets; do mkdir -p "$corpus/$t"; done
    # XML: the demo scene, the shared scenes, the test scenes and every XML
    # snippet of the loader's tests.
    put mitsuba_xml scenes/*.xml tests/data/mitsuba/*.xml "$shared"/scenes/*.xml
    xml_from_tests "$corpus/mitsuba_xml"
    # OBJ and PLY: the meshes of the tests, of fuzz/meshes (ASCII, binary
    # little and big endian) and of the shared scenes (but the 7 MB knot).
    put obj tests/data/mitsuba/*.obj fuzz/meshes/*.obj "$shared"/scenes/*.obj
    put ply tests/data/mitsuba/*.ply fuzz/meshes/*.ply
    chmod -R u+w "$corpus"
    # Fields: tiny builds of the shared scenes (both transports), with the
    # release binary (VLF=path to use another).
    local vlf=${VLF:-}
    if [ -z "$vlf" ]; then
        nice -n 19 cargo build --release --quiet
        vlf=target/release/vlf
    fi
    local out=$corpus/field_file
    local scenes=$shared/scenes
    [ -d "$scenes" ] || scenes=scenes
    for s in paper_a_front paper_a_inside meshes_lens near_lens; do
        [ -f "$scenes/$s.xml" ] || continue
        nice -n 19 "$vlf" build "$scenes/$s.xml" -o "$out/$s.vlf" -n 6 -m 2 \
            --threads 1 --max-cycles 2 --direct-samples 4 >/dev/null 2>&1
    done
    if [ -f "$scenes/paper_a_front.xml" ]; then
        nice -n 19 "$vlf" build "$scenes/paper_a_front.xml" -o "$out/paper_transport.vlf" \
            -n 4 -m 2 --threads 1 --max-cycles 2 --transport paper --direct field >/dev/null 2>&1
    fi
    # The same fields with stored (uncompressed) zstd blocks, so that byte
    # changes reach the subfield decoder.
    for f in "$out"/*.vlf; do
        python3 fuzz/raw_blocks.py "$f" "$out/raw_$(basename "$f")"
    done
    for t in $targets; do echo "$t: $(ls "$corpus/$t" | wc -l) seeds"; done
}

# The dictionary of a target, if it has one.
dict_args() {
    [ -f "$root/fuzz/$1.dict" ] && echo "-dict=$root/fuzz/$1.dict"
    true
}

case ${1:-} in
    install) cargo install cargo-fuzz ;;
    seeds) seeds ;;
    build) (cd fuzz && nice -n 19 cargo fuzz build) ;;
    run)
        target=$2
        seconds=$3
        [ -d "$corpus/$target" ] || seeds
        # The corpus grows in fuzz/corpus/TARGET; crashes land in fuzz/artifacts/TARGET.
        # shellcheck disable=SC2046
        (cd fuzz && nice -n 19 cargo fuzz run "$target" -- \
            -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 \
            -print_final_stats=1 $(dict_args "$target"))
        ;;
    repro) (cd fuzz && cargo fuzz run "$2" "$(realpath "$3")") ;;
    *) sed -n '2,15p' "$0"; exit 2 ;;
esac
