"""Building, loading and running the encoder: model folders, tagbert-base, TagEncoder, embedding
(ONNX Runtime or PyTorch), the store, the neighbor index and export. Imports the core and tagbert.data."""
