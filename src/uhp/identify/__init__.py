"""Grey-box identification of the UHP's parameters from logs."""
