"""Moving objects: the pose estimator, the online re-fit of the mapping and its worker processes."""
