"""Packaging beyond pyproject.toml: the design card keeps configs/ and model_cards/ at the top of
the repository, and the installed package reads them, so the build maps them into the package
(tagbert.configs, tagbert.model_cards). Everything else is in pyproject.toml."""
from setuptools import find_packages, setup

MAPPED = {"tagbert.configs": "configs", "tagbert.model_cards": "model_cards"}

setup(packages=find_packages(include=["tagbert", "tagbert.*"]) + list(MAPPED), package_dir=MAPPED)
