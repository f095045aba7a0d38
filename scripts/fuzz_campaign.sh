#!/usr/bin/env bash
# A long fuzzing campaign over grains' input files (docs/reliability.md).
#
#   scripts/fuzz_campaign.sh [TOTAL] [CHUNK] [SEED] [OUT] [JOBS]
#
# checks inputs 0..TOTAL (default 1000000) of campaign SEED (default 1) in
# chunks of CHUNK inputs (default 50000), JOBS chunks at a time (default 1),
# each chunk in examples/fuzz_campaign.rs, whose children run under a 4 GiB
# memory limit so that an allocation failure kills a child, not the
# campaign. A chunk whose report OUT/chunk-SEED-START.txt exists is skipped:
# an interrupted campaign resumes where it stopped, and campaigns with other
# seeds partition the input space. The totals are printed at the end;
# minimal reproducers of every distinct failure are in OUT/failures/.
set -euo pipefail
TOTAL=${1:-1000000}
CHUNK=${2:-50000}
SEED=${3:-1}
OUT=${4:-fuzz-out}
JOBS=${5:-1}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
# the checkout whose files are the seeds (FUZZ_ROOT, default this one): a
# campaign that spans commits keeps one corpus, and so one input per index,
# by pointing at a frozen worktree
CORPUS=${FUZZ_ROOT:-$ROOT}
cd "$ROOT"
cargo build --release --example fuzz_campaign >&2
mkdir -p "$OUT"
# a copy, so that a rebuild during the campaign does not pull the binary away
BIN="$(cd "$OUT" && pwd)/fuzz_campaign"
cp "$ROOT/target/release/examples/fuzz_campaign" "$BIN.tmp" && mv "$BIN.tmp" "$BIN"
starts=()
for ((s = 0; s < TOTAL; s += CHUNK)); do
    [[ -e "$OUT/chunk-$SEED-$s.txt" ]] || starts+=("$s")
done
echo "campaign seed $SEED: ${#starts[@]} chunks of $CHUNK to check, out of $(((TOTAL + CHUNK - 1) / CHUNK))" >&2
if ((${#starts[@]} > 0)); then
    printf '%s\n' "${starts[@]}" |
        xargs -P "$JOBS" -I{} sh -c \
            'n=$(( '"$TOTAL"' - {} )); [ $n -gt '"$CHUNK"' ] && n='"$CHUNK"'; \
             nice -n 10 "'"$BIN"'" --root "'"$CORPUS"'" --seed '"$SEED"' --start {} --count $n --out "'"$OUT"'" > /dev/null'
fi
# totals over every chunk of this seed
cat "$OUT"/chunk-"$SEED"-*.txt | awk '
    /^inputs/ {
        for (i = 1; i <= NF; i++) {
            if ($i == "inputs") n += $(i + 1)
            if ($i == "accepted") a += $(i + 1)
            if ($i == "(ran") r += $(i + 1) + 0
            if ($i == "refused" && $(i + 1) ~ /^[0-9]+$/) { rf += $(i + 1); ri += $(i + 5) }
            if ($i == "position") u += $(i + 1)
            if ($i == "failures") f += $(i + 1)
        }
    }
    /^seed/ { secs += $6 }
    /^FAILURE/ { print }
    END {
        printf "total: inputs %d | accepted %d (ran %d) | refused %d (status 2) + %d (status 1) | unpositioned %d | failures %d | %.0f s of checking\n", n, a, r, rf, ri, u, f, secs
    }'
