# tagbert-base, the release encoder shipped in the package (tagbert/models/tagbert-base), trained
# on this project's 2-core CPU in at most 100 minutes of wall time. Reproduce it with
#   ./scripts/train_base.sh     # tagbert prepare, accelerate launch tagbert/pretrain.py, tagbert eval,
#                               # then scripts/release_base.py copies the model into the package
# Choices and why (measurements in docs/results.md):
# - data: the Helsinki extract plus 200,000 draws from the iD presets (163k unique), half of them with
#   generated irrelevant tags. South-east Finland, 5% of the presets and three irrelevant-key
#   families (gnis, uk, canada) are held out, so that `tagbert eval --run runs/base` measures data and
#   keys training never saw (the price: tagbert-base never saw those families varied).
#   Three additions for the third release (docs/results.md, "tagbert-base: the shipped release"):
#   400 invented import databases (coined_imports: namespaces no list names, so invariance is learnt
#   for import tags in general: the withheld families went from 0.904-0.931 to 0.977), 30% of the
#   synthetic road attribute values taken from the real inputs (real_values: `surface=cobblestone`
#   is a third of Helsinki's surfaces and in no iD field), and 30% of generated names with a word of
#   a tag value (value_word_names: `name=Luin Living` must not read as `living_street`).
# - pairs: 4 pairs per group (the paper's 20 is for a planet of groups; a CPU budget sees a third of
#   an epoch, so more distinct groups teach more than repeats); positives get generated irrelevant
#   tags (at most 4 per text: tokens are what a CPU step pays for), anchors too; one-edit hard
#   negatives favour road/lane and POI keys 4:1 and edit numbers to their neighbors.
#   (pairs.swap_names 0.3 was tried for a third release and not shipped: docs/history.md.)
# - tokenizer: 12,000 tokens; tags whose value is a number or yes/no are single tokens
#   (tokenizer.whole_tags: numbers: `lanes=2`, `maxspeed=50`, `oneway=yes`), because the first
#   release, with `lanes=` and `2` as separate tokens, learnt to ignore every number (lanes=2 vs 3
#   at cosine 0.999): a value token that means the same after any key is what irrelevant tags
#   vary most. Word values (`highway=primary`) stay key + value tokens. 15-30% fewer tokens.
# - model: 2 layers of 144: at a fixed CPU budget more steps helped more than depth (configs/cpu.yaml),
#   and inference stays far above 10x MiniLM; max_seq_length 256 truncates 0.13% of the real
#   Helsinki tagsets (96 tokens, the earlier releases': 7.3%, and a dropped URL could bring a tag
#   into the window; padding follows each mini-batch's longest text, so short texts cost the same).
#   No dropout: training sees a fraction of one epoch, and on this CPU dropout's random masks
#   took a fifth of each step (perf, serial bernoulli sampling).
# - train: the paper's symmetric loss, group-masked, at InfoNCE scale 10 (20, the sentence-transformers
#   default, leaves one-edit negatives at cosine 0.75; at 10 that gap still has gradient); batch 128,
#   1,200 steps with 5% warm-up. The shipped run used the cached loss (cached_symmetric, mini-batch
#   32): about 1.5 s per step alone on this 2-core machine, 31 minutes, with 5 minutes of
#   `tagbert prepare` before it. The same loss uncached (symmetric: a batch of 128 fits in memory
#   many times over) embeds each text once, in length-sorted chunks: a third of the CPU time per
#   step, the same loss curve (200 steps: every logged loss within 2.1e-7, docs/results.md, issue 35);
#   the weights agree to float rounding, not to the byte: `--set train.loss=cached_symmetric` is the
#   release's exact recipe. 2,000 steps were tried and not shipped (docs/history.md).
#   train.class_batches (0.3, at 1,200 and 2,400 steps) lifts POI retrieval past 0.95 and costs
#   invariance to brands and import tags, so it stays off here (docs/history.md, #26 candidates).
data:
  inputs: [bundled:helsinki]
  out_dir: runs/base
  synthetic_tagsets: 200000
  synthetic_irrelevant: 0.5
  heldout_presets: 0.05
  heldout_families: [gnis, uk, canada]
  coined_imports: 400
  real_values: 0.3
  value_word_names: 0.3
  seed: 0
tokenizer:
  vocab_size: 12000
  whole_tags: numbers
pairs:
  pairs_per_group: 4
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
  num_layers: 2
  num_heads: 4
  intermediate_size: 576
  max_seq_length: 256
  dropout: 0.0
train:
  loss: symmetric
  batch_size: 128
  mini_batch_size: 32      # read by the cached losses only
  max_steps: 1200
  learning_rate: 0.001
  scale: 10.0
  warmup_ratio: 0.05
  hard_negatives: true
  eval_steps: 200
  eval_pairs: 1024
  save_steps: 200
  save_total_limit: 2
  logging_steps: 25
  seed: 0
