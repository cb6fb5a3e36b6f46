"""One side's world: its configs (boxes, valves, the side as a whole), the plant with its robot,
table, blocks and valves, the valve's model and friction, and moving blocks."""
