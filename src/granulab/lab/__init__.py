"""The laboratory procedures, written as plain Python on top of the engine."""
