# A tiny run for tests: small vocabulary, few pairs, one layer, a few dozen steps.
data:
  inputs: [bundled]
  out_dir: runs/tiny
tokenizer:
  vocab_size: 1000
pairs:
  pairs_per_group: 2
  val_fraction: 0.2
  hard_negatives: true
model:
  num_layers: 1
  num_heads: 4
  intermediate_size: 288
  max_seq_length: 32
train:
  loss: cached
  batch_size: 64
  mini_batch_size: 32
  max_steps: 30
  learning_rate: 0.002
  warmup_ratio: 0.1
  eval_steps: 15
  eval_pairs: 256
  eval_triplets: 500
  save_steps: 10
  save_total_limit: 2
  logging_steps: 5
