"""Who drives the local robot: the scripted operator and its hand, the camera-watching operator,
and a person through Meshcat."""
