"""The UHP digital twin: simulator, sensors, truth robot."""
