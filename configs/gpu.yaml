# The best encoder at the paper's scale, for a GPU user: the released script's shape (6 layers of
# 144, batch 5120 with GradCache mini-batches of 1024, 4 epochs, lr 1e-3 with 10% warm-up, fp16)
# with tagbert-base's data, tokenizer and loss choices instead of the script's weaknesses
# (configs/paper.yaml keeps them: `lanes=` and `2` as separate tokens, which taught the first
# release to ignore numbers; no invented import databases, real values or value-word names; 64
# tokens where SDTagNet's HD-map model reads 256).
#   tagbert prepare --config configs/gpu.yaml --set 'data.inputs=[planet.osm.pbf]'
#   accelerate launch --multi_gpu --num_processes 8 --mixed_precision fp16 tagbert/pretrain.py --config configs/gpu.yaml
#
# What is measured here and what is not (docs/results.md, "A GPU recipe"):
# - measured, on this project's 2-core CPU: the data, tokenizer and loss choices below, at
#   tagbert-base's scale (2 layers, batch 128, 1,200 steps), as the releases in docs/history.md
#   measured them; and that this config's step runs and fits in memory at the 1024 mini-batch
#   (a few steps with the batch scaled down by --set, in fp32: a CPU ignores fp16);
# - not measured: 6 layers, batch 5120, 4 epochs or fp16 together with these choices, on any data;
#   whether 20 pairs per group beat tagbert-base's 4 on a planet of groups; the learning rate at this
#   batch with train.scale 10 (the authors' 1e-3 went with their loss's default scale, 20). Run
#   `tagbert eval` on the result beside tagbert-base before you trust it.
# - train.class_batches stays off, as in configs/base.yaml. At batch 128 it lifted POI retrieval
#   past 0.95 and cost invariance to irrelevant tags (docs/history.md, the sixteenth candidate). It
#   exists because a random batch of 128 seldom holds two values of one key: on tagbert-base's pairs
#   it holds about 2 restaurants with a cuisine, where a batch of 5120 holds about 78. Whether a
#   batch this large separates class values without it is not measured.
data:
  inputs: [bundled:helsinki]          # list your countries or the planet here
  out_dir: runs/gpu
  synthetic_tagsets: 200000           # the iD presets, half with generated irrelevant tags
  synthetic_irrelevant: 0.5
  heldout_presets: 0.05               # so that `tagbert eval --run runs/gpu` measures unseen presets
  heldout_families: [gnis, uk, canada]
  coined_imports: 400                 # invented import databases: invariance to import tags in general
  real_values: 0.3
  value_word_names: 0.3
  seed: 0
tokenizer:
  vocab_size: 12000
  whole_tags: numbers                 # lanes=2, maxspeed=50, oneway=yes as single tokens
pairs:
  pairs_per_group: 20                 # the paper's; tagbert-base's 4 is for a CPU budget
  val_fraction: 0.05
  augment_multi_member: 0.5
  generated_irrelevant: 0.7
  anchor_irrelevant: 0.4
  hard_negatives: true
  focus_keys_weight: 4.0
  numeric_neighbors: 0.6
  seed: 0
model:
  hidden_size: 144
  num_layers: 6
  num_heads: 4
  intermediate_size: 576
  max_seq_length: 256                 # what SDTagNet's map model reads
  dropout: 0.0
train:
  loss: cached_symmetric              # group-masked symmetric InfoNCE; memory follows mini_batch_size
  batch_size: 5120                    # global batch over all processes
  mini_batch_size: 1024
  epochs: 4
  learning_rate: 0.001
  scale: 10.0
  warmup_ratio: 0.1
  mixed_precision: fp16
  hard_negatives: true
  eval_steps: 100
  eval_pairs: 4096
  save_steps: 100
  save_total_limit: 3
  logging_steps: 10
  seed: 0
