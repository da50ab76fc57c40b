"""Pretraining: the loss, the batch sampler, the trainer wiring and the model card. The entry point is
tagbert/pretrain.py. Imports every layer below it."""
