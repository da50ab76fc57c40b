# The paper's recipe as its authors released it (SDTagNet, NeurIPS 2025, training script):
# a 6-layer 144-d BERT from scratch, CachedMultipleNegativesSymmetricRankingLoss with mini-batch
# 1024 (here its group-masked twin, train.loss: cached_symmetric), batch 5120, 4 epochs, learning
# rate 1e-3 with 10% warm-up, fp16, 20 pairs per unique relevant tagset, on every unique tagset of
# the planet. Differences, each on purpose:
# - the loss masks same-group candidates (the authors' unmasked loss pushes apart in-batch texts
#   that share relevant tags; see tagbert/training/loss.py);
# - the corpus adds the iD presets and generated irrelevant tags (data.synthetic_tagsets,
#   pairs.generated_irrelevant), as configs/base.yaml does; set them to 0 for the authors' data alone.
# Meant for large OSM inputs (countries, the planet) on GPUs: list your files under data.inputs.
#   accelerate launch --multi_gpu --num_processes 8 tagbert/pretrain.py --config configs/paper.yaml
# On the bundled data alone it gives only a few dozen optimizer steps per epoch, far too few for a
# from-scratch model; configs/base.yaml is the setting that trains tagbert-base on a CPU.
data:
  inputs: [bundled]
  out_dir: runs/paper
  synthetic_tagsets: 200000
  synthetic_irrelevant: 0.5
tokenizer:
  vocab_size: 8000
pairs:
  pairs_per_group: 20
  val_fraction: 0.05
  generated_irrelevant: 0.7
  anchor_irrelevant: 0.3
  hard_negatives: false
model:
  hidden_size: 144
  num_layers: 6
  num_heads: 4
  intermediate_size: 576
  max_seq_length: 64
train:
  loss: cached_symmetric   # GradCache: memory follows mini_batch_size, not the 5120 batch
  batch_size: 5120         # global batch over all processes
  mini_batch_size: 1024
  epochs: 4
  learning_rate: 0.001
  warmup_ratio: 0.1
  mixed_precision: fp16
  hard_negatives: false
  eval_steps: 100
  eval_pairs: -1
  save_steps: 100
  save_total_limit: 3
  logging_steps: 10
