"""Wire-level simulators: the real drivers talk to these over their real transports."""
