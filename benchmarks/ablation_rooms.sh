#!/bin/bash
# Session-2 ablation: the four parameterisations, real (v2) shape AE, the committed recipe,
# 6 minutes each (two at a time), then 1,024 raw scenes each with FID.
cd "$(dirname "$0")/.."
source .venv/bin/activate
R=runs/h5b/train_ref1024_v2.jsonl
train() {
  V=$1; O=runs/abl2_$V; mkdir -p $O; cp runs/rooms_v3/room_codes_* $O/
  sgpredict train rooms --variant $V --data data/synth --out $O --config configs/rooms.toml \
    --set train.max_minutes=6 --set model.net.dropout=0 --set train.lr_decay_every=0 --json > $O.log 2>&1
  python benchmarks/rooms_quality.py $O/model.pt --out $O/q --ref $R --n 1024 --raw --fid > $O/q.log 2>&1
}
date -u > runs/abl2.start
train cont-label-disc-edge & train disc-label-disc-edge & wait
date -u > runs/abl2.half
train disc-label-cont-edge & train cont-label-cont-edge & wait
date -u > runs/abl2.end
