"""A broken plugin for the tests: importing it raises."""
1 / 0
