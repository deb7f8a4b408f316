"""How a rig becomes a creature: roles of bones, mass properties, bodies and joints, the spec."""
