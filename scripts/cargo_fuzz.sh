#!/usr/bin/env bash
# The cargo-fuzz (libFuzzer) target over grains' input files
# (fuzz/fuzz_targets/scenario.rs, docs/reliability.md).
#
#   scripts/cargo_fuzz.sh [SECONDS]     # default 300
#
# needs the nightly toolchain (rustup toolchain install nightly) and installs
# cargo-fuzz if it is missing. The seed corpus is every scenario, sweep and
# point-set file of the repository, each prefixed with the byte that makes
# the target read it as what it is (0 scenario, 1 sweep, 2 point set), in
# fuzz/corpus/scenario (kept between runs, not in git). Crashes go to
# fuzz/artifacts/scenario/; `cargo +nightly fuzz run scenario FILE` replays one.
set -euo pipefail
SECS=${1:-300}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
C=fuzz/corpus/scenario
mkdir -p "$C"
find scenarios tests/scenarios tests/fuzz_regressions plugins/*/scenarios -name '*.ron' ! -name '*.expect.ron' 2>/dev/null |
    while read -r f; do
        case "$f" in
            *.sweep.ron) k='\001' ;;
            */figures/*) k='\002' ;;
            *) k='\000' ;;
        esac
        { printf "$k"; cat "$f"; } > "$C/seed-$(echo "$f" | tr / _)"
    done
# -rss_limit_mb: an allocation above 4 GiB is a crash (the limits issue);
# -timeout: an input checked for more than 60 s is a hang
cargo +nightly fuzz run scenario "$C" -- \
    -max_total_time="$SECS" -rss_limit_mb=4096 -timeout=60 -max_len=131072 -print_final_stats=1
