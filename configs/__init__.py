"""The shipped run configs (installed as tagbert.configs; setup.py maps this folder in): --config base."""
