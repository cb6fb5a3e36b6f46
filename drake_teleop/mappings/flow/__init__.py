"""The neural-network mapping of the paper's Section V: a Real NVP flow and an orientation
network."""
