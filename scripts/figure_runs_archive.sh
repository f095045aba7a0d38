#!/usr/bin/env bash
# Keep a figure's completed full runs in the repository, so that a full
# figure made over several sessions (or machines) never runs them twice.
#
#   scripts/figure_runs_archive.sh save FIGURE [TREE]      # TREE: runs/figures
#   scripts/figure_runs_archive.sh restore FIGURE [TREE]
#
# `save` copies every run of TREE/FIGURE/runs whose meta.json says
# `completed` into docs/figures/full/runs/FIGURE/NAME/, with the files the
# figure's analysis reads (meta.json, scenario.ron, the profiles and scalars)
# and without the checkpoint, the PNGs, the snapshots and the long time
# series. `restore` copies them back into TREE, never over an existing run
# folder. A restored folder holds a completed run of the same scenario, so
# `grains figure FIGURE` skips it (the sweep runner compares scenario.ron
# with the point's resolved scenario: a run of another code version or
# point set is stale and runs again).
set -euo pipefail
CMD=${1:?save or restore}
FIG=${2:?figure name}
TREE=${3:-runs/figures}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
ARCH="$ROOT/docs/figures/full/runs/$FIG"
RUNS="$TREE/$FIG/runs"
case "$CMD" in
save)
    n=0
    for d in "$RUNS"/*/; do
        d=${d%/}
        [[ -f "$d/meta.json" ]] || continue
        grep -q '"status": *"completed"' "$d/meta.json" || continue
        name=$(basename "$d")
        mkdir -p "$ARCH/$name"
        find "$d" -maxdepth 1 -type f \
            ! -name checkpoint.bin ! -name '*.png' ! -name timeseries.csv ! -name energy.csv \
            ! -name '*.vtp' ! -name '*.pvd' ! -name '*.dump' ! -name '*.tmp' \
            -exec cp {} "$ARCH/$name/" \;
        n=$((n + 1))
    done
    echo "saved $n completed runs of $FIG into $ARCH"
    ;;
restore)
    [[ -d "$ARCH" ]] || { echo "no archived runs of $FIG in $ARCH"; exit 0; }
    mkdir -p "$RUNS"
    n=0
    for a in "$ARCH"/*/; do
        a=${a%/}
        name=$(basename "$a")
        if [[ -e "$RUNS/$name" ]]; then
            echo "kept $RUNS/$name (exists)"
            continue
        fi
        cp -r "$a" "$RUNS/$name"
        n=$((n + 1))
    done
    echo "restored $n archived runs of $FIG into $RUNS"
    ;;
*)
    echo "usage: $0 save|restore FIGURE [TREE]" >&2
    exit 2
    ;;
esac
