#!/bin/sh
# Thin-lens frame time against the pinhole frame of the same view, in one
# run, alternating: the traced lens (--thin-lens traced), the pinhole
# (--aperture 0) and the sampled lens (the default), each `vlf render --stats`
# (mean over 10 frames), ROUNDS rounds; prints every frame time and the
# best of each with the ratios.
# Usage: scripts/lens_timing.sh VLF FIELD [ROUNDS] [extra render args]
vlf=$1; field=$2; rounds=${3:-3}; shift 3 2>/dev/null || shift $#
out=$(mktemp -d)
for r in $(seq "$rounds"); do
  for mode in traced pinhole sampled; do
    case $mode in
      traced) extra="--thin-lens traced" ;;
      pinhole) extra="--aperture 0" ;;
      sampled) extra="" ;;
    esac
    # shellcheck disable=SC2086
    ms=$("$vlf" render "$field" -o "$out/$mode.exr" --stats $extra "$@" 2>&1 |
      sed -n 's/^frame: \([0-9.]*\) ms.*/\1/p')
    echo "round $r $mode $ms ms"
    echo "$ms" >>"$out/$mode"
  done
done
best() { sort -n "$out/$1" | head -1; }
t=$(best traced); p=$(best pinhole); s=$(best sampled)
echo "best: traced $t ms, pinhole $p ms, sampled $s ms"
awk -v t="$t" -v p="$p" -v s="$s" 'BEGIN { printf "traced/pinhole %.2f, sampled/pinhole %.2f, sampled/traced %.1f\n", t/p, s/p, s/t }'
rm -rf "$out"
