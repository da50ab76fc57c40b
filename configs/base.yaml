# tagbert-base, the release encoder shipped in the package (tagbert/models/tagbert-base), trained
# on this project's 2-core CPU within 100 minutes of wall time:
#   tagbert prepare --config configs/base.yaml
#   accelerate launch --num_processes 1 --num_cpu_threads_per_process 2 tagbert/pretrain.py --config configs/base.yaml
#   python scripts/release_base.py runs/base        # copy the model into the package, eval into its card
# Choices (each measured; see docs/results.md):
# - data: the Helsinki extract plus synthetic tagsets from the iD presets, a share of them with
#   generated irrelevant tags. The south-east Finland extract, 5% of the presets and the
#   irrelevant-key families below are held out, so that `tagbert eval --run runs/base` measures
#   data and keys training never saw.
# - pairs: few pairs per group (4, not the paper's 20) and many groups: at a CPU's budget of steps
#   more distinct tagsets teach more than repeats; positives get generated irrelevant tags, and
#   one-edit hard negatives focus on road/lane and POI keys and edit numbers to their neighbours.
data:
  inputs: [bundled:helsinki]
  out_dir: runs/base
  synthetic_tagsets: 200000
  synthetic_irrelevant: 0.5
  heldout_presets: 0.05
  heldout_families: [gnis, uk, canada]
  seed: 0
tokenizer:
  vocab_size: 8000
pairs:
  pairs_per_group: 4
  val_fraction: 0.05
  augment_multi_member: 0.5
  generated_irrelevant: 0.7
  anchor_irrelevant: 0.4
  hard_negatives: true
  focus_keys_weight: 4.0
  numeric_neighbours: 0.6
  seed: 0
model:
  hidden_size: 144
  num_layers: 2
  num_heads: 4
  intermediate_size: 576
  max_seq_length: 96
train:
  loss: cached_symmetric
  batch_size: 128
  mini_batch_size: 32
  max_steps: 1200
  learning_rate: 0.001
  warmup_ratio: 0.05
  hard_negatives: true
  eval_steps: 200
  eval_pairs: 1024
  save_steps: 200
  save_total_limit: 2
  logging_steps: 25
  seed: 0
