"""INS error propagation. `schuler` holds the single-axis vertical-indicating platform."""
