"""The iterative mapping of the paper's Section IV (Algorithm 1) and its compiled kernels."""
