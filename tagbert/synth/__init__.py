"""The synthetic data: tagsets drawn from the iD presets, the irrelevant-tag generator and
invented import databases, and a run's relevance definition (which holds their namespaces).
Imports the core only."""
