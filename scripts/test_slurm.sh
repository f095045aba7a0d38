#!/usr/bin/env bash
# `grains sweep --slurm` against a real single-node SLURM (scripts/slurm_local.sh):
# a tiny 3-point sweep is written as a job array, submitted with sbatch,
# waited for, gathered with --collect, and its results table checked
# against the same sweep run locally (identical apart from wall times).
#
# Prints `SKIPPED: <reason>` and exits 0 when SLURM cannot be set up or
# cannot run a trivial job here; fails (exit 1) when SLURM runs but the
# sweep is wrong.
set -uo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
t0=$(date +%s)

skip() {
	echo "SKIPPED: $*"
	exit 0
}
fail() {
	echo "FAILED: $*" >&2
	exit 1
}

if [ "$(id -u)" != 0 ]; then
	skip "SLURM needs root to install and start its daemons (run as root)"
fi
# daemons started by this test are stopped at its end; running ones are kept
if command -v scontrol >/dev/null && scontrol ping 2>/dev/null | grep -q "is UP"; then
	started_here=false
else
	started_here=true
fi
cleanup() {
	rm -rf "${WORK:-/nonexistent-grains-test}"
	if $started_here; then bash "$ROOT/scripts/slurm_local.sh" stop; fi
}
trap cleanup EXIT
setup_log=$(mktemp)
if ! bash scripts/slurm_local.sh 2>"$setup_log"; then
	reason=$(tail -1 "$setup_log")
	cat "$setup_log" >&2
	skip "a local SLURM could not be started: ${reason#slurm_local: }"
fi
cat "$setup_log" >&2

set -e
cargo build --release --quiet --bin grains
GRAINS="$ROOT/target/release/grains"
WORK=$(mktemp -d /tmp/grains-test-slurm.XXXXXX)
# the tasks inherit this: a test never touches the user's packing cache
export GRAINS_CACHE="$WORK/packing_cache"

cat >"$WORK/tiny.ron" <<'EOF'
(
    name: "tiny",
    seed: 5,
    grains: (count: 60),
    cell: (width: 8.0),
    walls: (speed: 1.0),
    run: (warmup_strain: 0.1, steady: None, strain: 0.15, max_prepare_time: 20.0),
    observables: [
        TimeSeries(every: 50),
        Rheology(every: 20, write_every: 50, mu_c: 0.3),
    ],
)
EOF
cat >"$WORK/speeds.ron" <<'EOF'
(
    name: "slurm_speeds",
    base: "tiny.ron",
    vary: [("walls.speed", [0.5, 1.0, 1.5])],
)
EOF

# the job array
"$GRAINS" sweep "$WORK/speeds.ron" --out "$WORK/slurm" --slurm --time 00:05:00 --partition debug --max-running 2
SCRIPT="$WORK/slurm/sweep.sbatch"
[ -f "$SCRIPT" ] || fail "no $SCRIPT"
grep -q "^#SBATCH --array=0-2%2$" "$SCRIPT" || fail "the script does not hold a 3-task array"
for p in speed=0.5 speed=1.0 speed=1.5; do
	[ -f "$WORK/slurm/$p/scenario.ron" ] || fail "no scenario for point $p"
done
set +e
job=$(cd "$WORK" && sbatch --parsable "$SCRIPT" 2>&1)
rc=$?
set -e
[ $rc = 0 ] || fail "sbatch refused the script: $job"
job=${job%%;*}
echo "test_slurm: submitted job array $job"

# wait for the array to leave the queue
deadline=$(($(date +%s) + 600))
while [ -n "$(squeue -h -j "$job" 2>/dev/null)" ]; do
	[ "$(date +%s)" -lt "$deadline" ] || {
		squeue -j "$job" >&2
		scancel "$job"
		fail "job $job still queued or running after 600 s"
	}
	sleep 2
done
echo "test_slurm: job $job done"
for k in 0 1 2; do
	log="$WORK/slurm/logs/${job}_$k.out"
	[ -f "$log" ] || fail "no log $log for task $k"
	grep -q "grains sweep task $k" "$log" || fail "task $k's log lacks its header: $(cat "$log")"
done

# gather, and compare with the same sweep run here
"$GRAINS" sweep "$WORK/speeds.ron" --out "$WORK/slurm" --collect
"$GRAINS" sweep "$WORK/speeds.ron" --out "$WORK/local" --jobs 2
T="$WORK/slurm/results.csv"
[ -f "$T" ] || fail "--collect wrote no $T"
[ "$(wc -l <"$T")" = 4 ] || fail "expected a header and 3 rows in $T, got: $(cat "$T")"
status_col=$(head -1 "$T" | tr ',' '\n' | grep -nx status | cut -d: -f1)
[ -n "$status_col" ] || fail "no status column in $T"
bad=$(tail -n +2 "$T" | cut -d, -f"$status_col" | grep -vx completed || true)
[ -z "$bad" ] || fail "points not completed under SLURM: $bad ($(cat "$T"))"
for c in label walls.speed n_grains gammadot_m ts_mu_top; do
	head -1 "$T" | tr ',' '\n' | grep -qx "$c" || fail "no column $c in $T"
done
strip() { # the table without the wall-time columns
	awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "wall_seconds" || $i == "particle_steps_per_second") drop[i] = 1 }
	{ s = ""; for (i = 1; i <= NF; i++) if (!(i in drop)) s = s (s == "" ? "" : ",") $i; print s }' "$1"
}
if ! diff <(strip "$T") <(strip "$WORK/local/results.csv") >&2; then
	fail "the SLURM table differs from the local one (above)"
fi
# a second --slurm has nothing left to submit
again=$("$GRAINS" sweep "$WORK/speeds.ron" --out "$WORK/slurm" --slurm 2>&1)
case "$again" in *"0 of 3 points to run"*) ;; *) fail "a second --slurm should find every point completed: $again" ;; esac
[ ! -f "$SCRIPT" ] || fail "a second --slurm should remove the script"
echo "test_slurm: OK: 3 points run as a SLURM job array, collected, identical to the local sweep ($(($(date +%s) - t0)) s)"
