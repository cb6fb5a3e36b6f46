"""The tasks the bilateral diagram is run on."""
