"""Packaging beyond pyproject.toml: the design card keeps configs/, model_cards/ and the evaluation
panels at the top of the repository, and the installed package reads them, so the build maps
them into the package (tagbert.configs, tagbert.model_cards, tagbert.panels). Everything else is
in pyproject.toml."""
from setuptools import find_packages, setup

MAPPED = {"tagbert.configs": "configs", "tagbert.model_cards": "model_cards", "tagbert.panels": "benchmarks/panels"}

setup(packages=find_packages(include=["tagbert", "tagbert.*"]) + list(MAPPED), package_dir=MAPPED)
