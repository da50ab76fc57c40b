# The README's main job (./scripts/quickstart.sh): the bundled OSM extracts, end to end, on a
# 2-core CPU in about ten minutes. Why it differs from configs/paper.yaml:
# - batch 256, not 5120: the bundled data gives ~86k training pairs, so 5120 would mean ~17
#   optimizer steps per epoch; a from-scratch BERT needs more steps than that to leave the
#   collapsed start (loss ~ ln(batch)). 256 in-batch negatives plus a hard negative per row is
#   enough contrast here, and 150 steps fit the time budget (~1 s per step on 2 cores).
# - the plain loss, not GradCache: a batch of 256 fits in memory many times over, so the cached
#   loss's second forward is pure cost (3.6 s against 0.9 s a step, the same loss to float
#   rounding; python eval/bench_train_step.py --config configs/cpu.yaml, docs/results.md).
# - 2 layers, not 4: half the cost per step; more steps in the budget helped more than depth.
# - max_steps 150 (~0.45 epoch) instead of 4 epochs, for the time budget.
# - hard negatives on: measured on 2,000 held-out one-edit triplets after 150 steps, pairs only
#   reached 64.8% triplet accuracy and pairs + one-edit hard negatives 71.2%.
# - learning rate 1e-3 with 10% warm-up and linear decay: from scratch at 144-d this is stable.
data:
  inputs: [bundled]
  out_dir: runs/quickstart
tokenizer:
  vocab_size: 8000
pairs:
  pairs_per_group: 20
  val_fraction: 0.1
  hard_negatives: true   # also needed for the held-out triplet evaluation
  seed: 0
model:
  hidden_size: 144
  num_layers: 2
  num_heads: 4
  intermediate_size: 576
  max_seq_length: 64
train:
  loss: plain
  batch_size: 256
  mini_batch_size: 128     # read by the cached losses only
  max_steps: 150
  learning_rate: 0.001
  warmup_ratio: 0.1
  hard_negatives: true
  eval_steps: 50
  eval_pairs: 1024
  save_steps: 50
  save_total_limit: 2
  logging_steps: 10
  seed: 0
