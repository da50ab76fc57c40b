"""The evaluation panels (installed as tagbert.panels; setup.py maps this folder in)."""
