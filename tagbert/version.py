"""tagbert's version: one place, read by the package and written into the files it makes."""
__version__ = "0.1.0"
