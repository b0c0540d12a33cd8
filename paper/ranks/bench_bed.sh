#!/bin/bash
# The fluidized bed's 1 → 2 rank timings of paper/ranks.md (sessions 14 and 15): each scene on
# 1 and 2 MPI ranks alternated, ROUNDS times, 0.2 τ (216 steps), for each binary of G in turn
# (several: an A/B within the same rounds, e.g. an older commit's build against this one);
# prints per run the loop's wall time and each rank's grains and seconds (step, computing in
# it, exchange before the deposit, deposit, pressure step, outputs) from summary.json, then
# per binary and scene the medians and the ratio of the medians. Run from the repository root
# after `cargo build --release --features mpi` and the bed state in paper/ranks/bed (the
# command in paper/ranks.md).
set -e
M="mpirun --allow-run-as-root --oversubscribe"; G=${G:-target/release/grainflow}; ROUNDS=${ROUNDS:-5}
SCENES=${SCENES:-"paper/ranks/fluidized_bed_3d_toc.toml paper/ranks/fluidized_bed_3d_toc_layers.toml"}
out=$(mktemp -d)
for r in $(seq $ROUNDS); do
  for s in $SCENES; do
    for g in $G; do
      for n in 1 2; do
        $M -n $n $g run $s --out $out/run --quiet --force --set run.duration=0.2 >/dev/null
        python3 - "$out/run/summary.json" "$(basename $s .toml)" $n "$g" >> $out/rows <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); t = s['rank_timing']
parts = ['step_seconds', 'compute_seconds', 'gas_exchange_seconds', 'deposit_seconds', 'pressure_seconds', 'output_seconds']
print(sys.argv[2], sys.argv[3], round(s['wall_seconds'], 3), sys.argv[4],
      ' '.join('/'.join(str(round(r.get(p, 0), 3)) for p in parts) + f"@{int(r['owned'])}" for r in t))
PY
        tail -1 $out/rows
      done
    done
  done
done
python3 - $out/rows <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
for scene in dict.fromkeys(r[0] for r in rows):
    for g in dict.fromkeys(r[3] for r in rows):
        w = {n: [float(r[2]) for r in rows if r[0] == scene and r[1] == n and r[3] == g] for n in ('1', '2')}
        pairs = [a / b for a, b in zip(w['1'], w['2'])]
        m1, m2 = statistics.median(w['1']), statistics.median(w['2'])
        print(f"{scene} ({g}): 1 rank median {m1:.3f} s, 2 ranks {m2:.3f} s, 1 -> 2 {m1 / m2:.2f}x "
              f"(pairs {' '.join(f'{p:.2f}' for p in pairs)})")
PY
