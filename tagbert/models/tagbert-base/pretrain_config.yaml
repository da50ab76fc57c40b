data:
  inputs:
  - bundled:helsinki
  out_dir: /work/main/runs/c11
  synthetic_tagsets: 200000
  synthetic_irrelevant: 0.5
  synthetic_irrelevant_max_tags: 6
  heldout_presets: 0.05
  heldout_families:
  - gnis
  - uk
  - canada
  family_weights: {}
  long_notes: 0.0
  brand_with_name: false
  value_word_names: 0.3
  real_values: 0.3
  coined_imports: 400
  seed: 0
relevance:
  file: null
  extra: []
  keep: []
tokenizer:
  vocab_size: 12000
  min_frequency: 2
  heldout_fraction: 0.05
  whole_tags: numbers
  max_texts: 1000000
  seed: 0
pairs:
  pairs_per_group: 4
  val_fraction: 0.05
  augment_multi_member: 0.5
  drop_irrelevant: 0.5
  transplant_max: 3
  generated_irrelevant: 0.7
  generated_max_tags: 4
  anchor_irrelevant: 0.4
  swap_names: 0.0
  hard_negatives: true
  focus_keys_weight: 4.0
  numeric_neighbours: 0.6
  shard_rows: 500000
  row_group_rows: 65536
  max_donors: 1000000
  max_relevant_tags: 2000000
  max_values_per_key: 100000
  max_names: 1000000
  seed: 0
model:
  hidden_size: 144
  num_layers: 2
  num_heads: 4
  intermediate_size: 576
  max_seq_length: 256
  dropout: 0.0
  init_std: 0.083
train:
  loss: cached_symmetric
  batch_size: 128
  mini_batch_size: 32
  epochs: 4.0
  max_steps: 1200
  learning_rate: 0.001
  warmup_ratio: 0.05
  weight_decay: 0.01
  scale: 10.0
  hard_negatives: true
  eval_steps: 200
  eval_pairs: 1024
  eval_triplets: 2000
  save_steps: 200
  save_total_limit: 2
  logging_steps: 25
  seed: 0
  num_workers: 0
  mixed_precision: 'no'
