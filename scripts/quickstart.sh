#!/usr/bin/env bash
# The main job, on a fresh machine or again: install (or reuse .venv), then on the bundled OSM
# extracts extract unique tagsets, train the tokenizer, build the pair dataset, pretrain with the
# CPU default config under Accelerate, and show what the model learned beside tagbert-base.
# The last line printed is the path of the final model folder.
source "$(dirname "$0")/_env.sh" baselines
CONFIG="${CONFIG:-configs/cpu.yaml}"

echo "[tagbert] 1/3 data: extract, tokenizer, pairs ($CONFIG)"
tagbert prepare --config "$CONFIG"

echo "[tagbert] 2/3 pretraining under Accelerate"
OUT="$(mktemp)"
trap 'rm -f "$OUT"' EXIT
# accelerate sets OMP_NUM_THREADS=1 unless told otherwise: give the one process every core
accelerate launch --num_processes 1 --num_machines 1 --mixed_precision no --dynamo_backend no \
  --num_cpu_threads_per_process "$(nproc)" tagbert/pretrain.py --config "$CONFIG" "$@" | tee "$OUT"
MODEL="$(tail -n 1 "$OUT")"

echo "[tagbert] 3/3 what it learned, beside the shipped tagbert-base"
echo "tagbert embed --model $MODEL \"lanes=2;oneway=yes\":"
tagbert embed --model "$MODEL" "lanes=2;oneway=yes"
tagbert probes --model "$MODEL" --model tagbert-base
echo "$MODEL"
