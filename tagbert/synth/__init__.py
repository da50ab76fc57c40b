"""The synthetic data: tagsets drawn from the iD presets, the irrelevant-tag generator and
invented import databases. Imports the core only."""
