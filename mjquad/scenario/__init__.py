"""What to fly: the scenario schema, its validation, TOML files, the built-in scenarios, disturbances."""
