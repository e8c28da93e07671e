"""Sample logs: their formats, channel maps, and estimating a log file."""
