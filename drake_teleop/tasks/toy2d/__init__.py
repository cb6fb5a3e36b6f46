"""The 2D toy scene of the paper's Section VI: its data, Table I and the Fig. 4 figures."""
