#!/usr/bin/env bash
# What the observables cost (issue 5: "Γ̇ and the stress profiles, asked for
# every 100 steps, add under 15 %"), measured against run-to-run noise.
#
# Runs `grains bench` on scenarios/bench_plain.ron (time series every 100
# steps) and scenarios/bench_observables.ron (the same cell, the same
# trajectory, plus Rheology and ShearRateField every 100 steps) in ROUNDS
# interleaved pairs (default 5), 1 thread, STEPS timed steps (default 20000),
# and prints per pair the wall and CPU ns per particle-step, the Observe set's
# share, and the extra cost; then the median and the range of the extra cost
# over the pairs. Interleaving puts both runs of a pair under the same
# machine conditions; the median discards a pair hit by a neighbour's burst.
#
# Environment: ROUNDS, STEPS, EVERY (if set, the observables' `every` is
# replaced by this value in a temporary copy of bench_observables.ron).
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ROUNDS="${ROUNDS:-5}"
STEPS="${STEPS:-20000}"
( cd "$REPO" && cargo build --release --quiet )
GRAINS="${CARGO_TARGET_DIR:-$REPO/target}/release/grains"
PLAIN="$REPO/scenarios/bench_plain.ron"
OBS="$REPO/scenarios/bench_observables.ron"
if [[ -n "${EVERY:-}" ]]; then
  TMP="$(mktemp -d)"
  trap 'rm -rf "$TMP"' EXIT
  sed -E "s/(Rheology|ShearRateField)\(every: 100/\1(every: $EVERY/g" "$OBS" > "$TMP/bench_observables.ron"
  OBS="$TMP/bench_observables.ron"
fi

echo "# observables cost  $(date -u +%Y-%m-%dT%H:%MZ)  $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
echo "# grains $(git -C "$REPO" rev-parse --short HEAD 2>/dev/null || echo '?'), load average at start: $(cut -d' ' -f1-3 /proc/loadavg), ${ROUNDS} pairs of ${STEPS} steps${EVERY:+, observables every $EVERY steps}"

field() { tr ' ' '\n' | sed -n "s/^$1=//p"; }
run() { "$GRAINS" bench "$1" --steps "$STEPS" --threads 1 | grep '^scenario='; }

printf '%-5s %12s %12s %12s %12s %10s %9s\n' pair plain_ns obs_ns plain_cpu obs_cpu observe extra
extras=()
for r in $(seq 1 "$ROUNDS"); do
  a="$(run "$PLAIN")"
  b="$(run "$OBS")"
  pw="$(field ns_per_particle_step <<<"$a")"; ow="$(field ns_per_particle_step <<<"$b")"
  pc="$(field cpu_ns_per_particle_step <<<"$a")"; oc="$(field cpu_ns_per_particle_step <<<"$b")"
  to="$(field t_Observe <<<"$b")"; tw="$(field wall_s <<<"$b")"
  ex="$(awk -v p="$pc" -v o="$oc" 'BEGIN { printf "%.1f", 100 * (o / p - 1) }')"
  sh="$(awk -v t="$to" -v w="$tw" 'BEGIN { printf "%.1f%%", 100 * t / w }')"
  printf '%-5s %12s %12s %12s %12s %10s %8s%%\n' "$r" "$pw" "$ow" "$pc" "$oc" "$sh" "$ex"
  extras+=("$ex")
done
printf '%s\n' "${extras[@]}" | sort -g | awk '{ v[NR] = $1 } END {
  m = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2
  printf "extra CPU cost of the observables: median %+.1f %% (range %+.1f to %+.1f %%, %d pairs)\n", m, v[1], v[NR], NR }'
