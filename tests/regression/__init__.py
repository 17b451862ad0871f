"""Regression against stored results: runs recorded before a refactoring must come out the same after it."""
