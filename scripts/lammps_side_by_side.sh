#!/usr/bin/env bash
# Side-by-side speed of grains and LAMMPS on the same walled shear cell, on
# this machine, in one go (issue 5).
#
#   1. builds grains (release);
#   2. runs the LAMMPS peer (../shared/peers/lammps/run.sh: installs the Debian
#      `lammps` package if missing, runs its decks serially, and on 2 MPI ranks
#      unless NO_PARALLEL=1); only the plain and the body-force decks are used;
#   3. runs `grains bench` on the equivalent scenarios, scenarios/bench_plain.ron
#      and scenarios/bench_bodyforce.ron (2000 grains, width 40, k_n/P = 1e4,
#      μ = 0.4, e = 0.1, V = 0.5, dt = t_c/50; buffer forces f̂_z = 0.25 and
#      micro-rheometer f̂_x = 0.1, H_m = 5; time series every 100 steps), on 1
#      and 2 threads;
#   4. prints particle-steps/s, simulated time per wall second and the ratios.
#
# The two codes do not take the same dt: grains' t_c is the no-tension
# calibrated contact time of two mean grains (the contact is overdamped at
# e = 0.1, so t_c < π/ω_d), LAMMPS' deck uses π/ω_d. Both ratios are printed:
# per particle-step (work rate) and per simulated time (what a user gets).
#
# Environment: NRUN (LAMMPS steps per timed segment, default 20000), STEPS
# (grains timed steps, default = NRUN), LAMMPS_PEER (default
# <repo>/../shared/peers/lammps), OUT_DIR (default /tmp/grains_side_by_side),
# NO_PARALLEL=1 (skip LAMMPS' 2-rank runs), QUICK=1 (LAMMPS' plain deck only;
# the body-force ratio is then not printed).
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PEER="${LAMMPS_PEER:-$REPO/../shared/peers/lammps}"
OUT="${OUT_DIR:-/tmp/grains_side_by_side}"
NRUN="${NRUN:-20000}"
STEPS="${STEPS:-$NRUN}"
mkdir -p "$OUT"

echo "# grains vs LAMMPS side by side  $(date -u +%Y-%m-%dT%H:%MZ)  $(nproc --all) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
echo "# grains $(git -C "$REPO" rev-parse --short HEAD 2>/dev/null || echo '?') (working tree may differ), load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"

( cd "$REPO" && cargo build --release --quiet )
GRAINS="${CARGO_TARGET_DIR:-$REPO/target}/release/grains"

# ---------------------------------------------------------------- LAMMPS
echo "# --- LAMMPS peer ($PEER/run.sh, NRUN=$NRUN)"
OUT_DIR="$OUT/lammps" NRUN="$NRUN" QUICK="${QUICK:-0}" NO_PARALLEL="${NO_PARALLEL:-0}" \
  bash "$PEER/run.sh" | tee "$OUT/lammps.txt"

# value of key=... in a line
kv() { grep -o "$1=[^ ]*" | head -1 | cut -d= -f2; }

lammps_line() { grep -E "^$1 " "$OUT/lammps/summary.txt" || true; }
lammps_dt() { grep '^PARAMS' "$OUT/lammps/$1.log" | head -1 | grep -o ' dt=[^ ]*' | cut -d= -f2; }

# ---------------------------------------------------------------- grains
echo "# --- grains bench (STEPS=$STEPS)"
for sc in plain bodyforce; do
  for t in 1 2; do
    "$GRAINS" bench "$REPO/scenarios/bench_$sc.ron" --steps "$STEPS" --threads "$t" \
      --json "$OUT/grains_${sc}_t$t.json" | tee "$OUT/grains_${sc}_t$t.txt"
  done
done

# ---------------------------------------------------------------- ratios
echo
echo "# --- summary (particle-steps/s counts the 2000 mobile grains; sim time = steps × dt per wall second)"
printf '%-34s %14s %12s %14s\n' "run" "particle-st/s" "dt" "time/wall-s"
row() { printf '%-34s %14.4g %12.4e %14.4f\n' "$1" "$2" "$3" "$4"; }
declare -A PSS SIM
for sc in plain bodyforce; do
  for t in 1 2; do
    line="$(grep '^scenario=' "$OUT/grains_${sc}_t$t.txt")"
    p="$(echo "$line" | kv particle_steps_per_s)"
    s="$(echo "$line" | kv sim_time_per_wall_s)"
    sps="$(echo "$line" | kv steps_per_s)"
    dt="$(awk -v a="$s" -v b="$sps" 'BEGIN { printf "%.6e", a / b }')"
    PSS[grains_${sc}_$t]="$p"; SIM[grains_${sc}_$t]="$s"
    row "grains bench_$sc ${t} thread(s)" "$p" "$dt" "$s"
  done
done
for deck in shear_cell shear_cell_bodyforce shear_cell_mpi2; do
  line="$(lammps_line "$deck")"
  [ -n "$line" ] || continue
  p="$(echo "$line" | kv particle_steps_per_s)"
  sps="$(echo "$line" | kv steps_per_s)"
  dt="$(lammps_dt "$deck")"
  s="$(awk -v a="$sps" -v b="$dt" 'BEGIN { printf "%.6f", a * b }')"
  PSS[$deck]="$p"; SIM[$deck]="$s"
  row "LAMMPS $deck" "$p" "$dt" "$s"
done

ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (b > 0) printf "%.2f", a / b; else printf "n/a" }'; }
echo
echo "# ratios grains / LAMMPS serial (targets of issue 5: ≥ 1.5× plain, ≥ 3× with body forces)"
echo "plain cell,      1 thread : particle-steps $(ratio "${PSS[grains_plain_1]}" "${PSS[shear_cell]}")×   simulated time $(ratio "${SIM[grains_plain_1]}" "${SIM[shear_cell]}")×"
echo "plain cell,      2 threads: particle-steps $(ratio "${PSS[grains_plain_2]}" "${PSS[shear_cell]}")×   simulated time $(ratio "${SIM[grains_plain_2]}" "${SIM[shear_cell]}")×"
if [ -n "${PSS[shear_cell_bodyforce]:-}" ]; then
  echo "body-force cell, 1 thread : particle-steps $(ratio "${PSS[grains_bodyforce_1]}" "${PSS[shear_cell_bodyforce]}")×   simulated time $(ratio "${SIM[grains_bodyforce_1]}" "${SIM[shear_cell_bodyforce]}")×"
  echo "body-force cell, 2 threads: particle-steps $(ratio "${PSS[grains_bodyforce_2]}" "${PSS[shear_cell_bodyforce]}")×   simulated time $(ratio "${SIM[grains_bodyforce_2]}" "${SIM[shear_cell_bodyforce]}")×"
fi
if [ -n "${PSS[shear_cell_mpi2]:-}" ]; then
  echo "plain cell, grains 2 threads / LAMMPS 2 MPI ranks: particle-steps $(ratio "${PSS[grains_plain_2]}" "${PSS[shear_cell_mpi2]}")×"
fi
# per simulated time at grains' default dt: the bench scenarios keep
# dt = t_c/50 so that old binaries can run them side by side, but the
# default is the accuracy study's 0.03 t_osc (docs/accuracy.md); the cost of
# a step barely depends on dt, so the time ratio scales with the dt ratio
DT_DEFAULT="$("$GRAINS" check "$REPO/scenarios/bench_plain.ron" 2>/dev/null | grep -o 't_osc = π√(m_eff/k_n)   = [0-9.e+-]*' | awk '{print $NF}' | awk '{ printf "%.6e", 0.03 * $1 }')"
if [ -n "$DT_DEFAULT" ]; then
  LDT="$(lammps_dt shear_cell)"
  echo "plain cell at grains' default dt = 0.03 t_osc = $DT_DEFAULT (LAMMPS $LDT): simulated time, 1 thread $(awk -v a="${PSS[grains_plain_1]}" -v b="${PSS[shear_cell]}" -v g="$DT_DEFAULT" -v l="$LDT" 'BEGIN { printf "%.2f", a / b * g / l }')×, 2 threads $(awk -v a="${PSS[grains_plain_2]}" -v b="${PSS[shear_cell]}" -v g="$DT_DEFAULT" -v l="$LDT" 'BEGIN { printf "%.2f", a / b * g / l }')×"
fi
# CPU-time basis (machines here are shared: a run that waited for a core is
# slowed in wall time; LAMMPS reports its "% CPU use", grains its CPU time)
g_cpu() { grep '^scenario=' "$OUT/grains_$1_t1.txt" | kv cpu_ns_per_particle_step; }
l_cpu() { lammps_line "$1" | grep -o 'cpu=[0-9.]*' | cut -d= -f2; }
if [ -n "$(g_cpu plain)" ] && [ -n "$(l_cpu shear_cell)" ]; then
  echo "per CPU second, 1 thread/rank: plain $(awk -v g="$(g_cpu plain)" -v p="${PSS[shear_cell]}" -v c="$(l_cpu shear_cell)" 'BEGIN { printf "%.2f", (1e9 / g) / (p / (c / 100)) }')×"
  if [ -n "${PSS[shear_cell_bodyforce]:-}" ]; then
    echo "per CPU second, 1 thread/rank: body forces $(awk -v g="$(g_cpu bodyforce)" -v p="${PSS[shear_cell_bodyforce]}" -v c="$(l_cpu shear_cell_bodyforce)" 'BEGIN { printf "%.2f", (1e9 / g) / (p / (c / 100)) }')×"
  fi
fi
echo "# load average at end: $(cut -d' ' -f1-3 /proc/loadavg)   outputs: $OUT"
