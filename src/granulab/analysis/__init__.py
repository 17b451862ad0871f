"""Analysis of recorded data: pure functions, no engine state."""
