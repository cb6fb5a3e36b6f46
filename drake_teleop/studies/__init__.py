"""Studies beyond one experiment: reliability under delay and loss, valve features, and the
simulated-driver comparison."""
