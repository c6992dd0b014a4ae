"""constraints stage."""
