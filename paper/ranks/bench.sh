#!/bin/bash
# The time-of-contact timings of paper/ranks.md: each case on 1 and 2 MPI ranks alternated,
# ROUNDS times; prints the loop's wall time and each rank's step and computing seconds (from
# summary.json's rank_timing). Run from the repository root after
#   cargo build --release --features mpi
# and, for the fluidized bed, the bed state in paper/ranks/bed (the command in paper/ranks.md).
set -e
M="mpirun --allow-run-as-root --oversubscribe"; G=${G:-target/release/grainflow}; ROUNDS=${ROUNDS:-3}
out=$(mktemp -d)
run() { # label ranks scene
  $M -n $2 $G run $3 --out $out/$1_$2 --quiet --force >/dev/null
  python3 -c "
import json; s=json.load(open('$out/$1_$2/summary.json')); t=s['rank_timing']
print('$1', 'ranks=$2', round(s['wall_seconds'], 3), 'step', [round(r['step_seconds'], 3) for r in t],
      'compute', [round(r['compute_seconds'], 3) for r in t], 'owned', [int(r['owned']) for r in t])"
}
for r in $(seq $ROUNDS); do
  for n in 1 2; do run bed $n paper/ranks/fluidized_bed_3d_toc.toml; done
  for n in 1 2; do run dry2d $n paper/ranks/toc_collapse_2d.toml; done
  for n in 1 2; do run dry3d $n paper/ranks/toc_collapse_3d.toml; done
  run weak2d 1 paper/ranks/toc_collapse_2d_half.toml
done
