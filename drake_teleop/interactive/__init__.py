"""A person in the loop: the browser-driven session, its logs, a headless-browser driver and its
latency benchmark."""
