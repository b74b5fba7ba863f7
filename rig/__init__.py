"""The rig: its configuration, device interfaces, and real and simulated backends."""
