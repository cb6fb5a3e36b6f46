"""What every layer shares: input errors and exit codes, typed YAML, atomic files, run manifests,
clean stops on signals, the pose type of configs, our Drake model package and plumbing systems."""
