#!/bin/bash
# one cell after another, interleaved: real MimicGen then ours, per variant
PEER=${PEER:-/tmp/peer}; HERE=$(cd "$(dirname "$0")" && pwd); cd "$PEER"; mkdir -p res
for v in 0 1 2; do
  s=$(date +%s.%N)
  venv/bin/python "$HERE/run_mg.py" res/mg_d$v.jsonl --config mg_cfg/Square_D$v.json --folder "$PEER/mg_out" --auto-remove-exp > res/mg_d$v.log 2>&1
  echo "mg D$v wall $(echo "$(date +%s.%N) - $s" | bc)" >> res/wall.txt
  s=$(date +%s.%N)
  "$HERE/../../.venv/bin/hybridgen" generate --source ours_src.hdf5 --task square_d$v --max-attempts 100 --seed 1 --out "$PEER/res/ours_d$v.hdf5" > res/ours_d$v.log 2>&1
  echo "ours d$v wall $(echo "$(date +%s.%N) - $s" | bc)" >> res/wall.txt
done
echo ALLDONE >> res/wall.txt
