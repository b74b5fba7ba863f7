"""In-process device twins: each samples the world the way its real device would."""
