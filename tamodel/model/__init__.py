"""The model layer: expressions, timed-automata networks, and their compiled form."""
