#!/usr/bin/env bash
# Reproduce tagbert-base, the release model shipped in tagbert/models/tagbert-base:
#   ./scripts/train_base.sh            # prepare, pretrain, evaluate, then copy into the package
# configs/base.yaml trains it on a 2-core CPU in at most 100 minutes of wall time (the model card
# in its folder records the measured time). Extra arguments go to tagbert/pretrain.py.
# The release was trained with the cached loss; base.yaml now trains the same loss uncached (3x
# faster, equal to float rounding): add `--set train.loss=cached_symmetric` for the release's bytes.
source "$(dirname "$0")/_env.sh" baselines
CONFIG="${CONFIG:-configs/base.yaml}"
RUN="$(python -c "import sys; from tagbert.config import load_config; print(load_config(sys.argv[1]).data.out_dir)" "$CONFIG")"
start=$(date +%s)

echo "[tagbert] 1/4 data: world corpus, tokenizer, pairs ($CONFIG)"
tagbert prepare --config "$CONFIG"
prepared=$(date +%s)

echo "[tagbert] 2/4 pretraining under Accelerate"
accelerate launch --num_processes 1 --num_machines 1 --mixed_precision no --dynamo_backend no \
  --num_cpu_threads_per_process "$(nproc)" tagbert/pretrain.py --config "$CONFIG" --no-progress "$@"
trained=$(date +%s)

echo "[tagbert] 3/4 evaluation with the baselines in the same run"
HF_HUB_OFFLINE=1 tagbert eval "$RUN/model" bag-of-tags bag-of-relevant-tags minilm --run "$RUN" -o "$RUN/eval" --max-bases 800 -q

echo "[tagbert] 4/4 release: copy the model and its card into the package"
python scripts/release_base.py "$RUN" --prepare-seconds $((prepared - start)) --train-seconds $((trained - prepared))
echo "[tagbert] wall time: prepare $((prepared - start)) s, pretrain $((trained - prepared)) s, total $(( $(date +%s) - start )) s"
