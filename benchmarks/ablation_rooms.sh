#!/bin/bash
# Ablation of the four parameterisations (paper Table 1): each variant trained for the same
# step budget with the committed recipe (configs/rooms.toml; dropout 0 and a constant learning
# rate for so short a run), then 1,024 raw scenes each against the first 1,024 training scenes
# with FID (benchmarks/rooms_quality.py).
#
#   bash benchmarks/ablation_rooms.sh                      # all four, one after another
#   VARIANTS="cont-label-disc-edge" bash benchmarks/ablation_rooms.sh
#   PREFIX=runs/abl3 STEPS=1212 EXTRA="--set model.pairwise_geometry=false" bash ...
#
# The Table-1 run of docs/results.md: PREFIX=runs/abl3 STEPS=1212.
cd "$(dirname "$0")/.."
source .venv/bin/activate
REF=${REF:-runs/train_ref1024.jsonl}
PREFIX=${PREFIX:-runs/abl3}
STEPS=${STEPS:-1212}
VARIANTS=${VARIANTS:-"disc-label-disc-edge cont-label-disc-edge disc-label-cont-edge cont-label-cont-edge"}
for V in $VARIANTS; do
  O=${PREFIX}_$V
  mkdir -p "$O"
  sgpredict train rooms --variant "$V" --data data/synth --out "$O" --config configs/rooms.toml \
    --set train.steps="$STEPS" --set train.max_minutes=120 --set model.net.dropout=0 \
    --set train.lr_decay_every=0 $EXTRA --json > "$O.log" 2>&1
  python -m benchmarks.rooms_quality "$O/model.pt" --out "$O/q" --ref "$REF" --n 1024 --raw \
    --fid > "$O/q.log" 2>&1
done
