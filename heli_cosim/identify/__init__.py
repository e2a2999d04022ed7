"""Grey-box identification of the plant (1)-(2) from a rig log."""
