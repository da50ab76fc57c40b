"""The data pipeline: OSM files -> unique tagsets -> corpus -> tokenizer and pairs (tagbert prepare).
Imports the core and tagbert.synth."""
