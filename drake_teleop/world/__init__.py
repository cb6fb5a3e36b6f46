"""One side's world: the plant with its robot, table, blocks and valves, moving blocks and valve
friction."""
