"""The model card template (installed as tagbert.model_cards; setup.py maps this folder in)."""
