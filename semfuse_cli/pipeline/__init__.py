"""Composition of the stages into runs: topic selection, configuration, the process loop."""
