"""The link between the two sides: the packet channel, delay-aware feedback, the safety layer,
the reference holds, their configs and the function that adds them to a diagram."""
