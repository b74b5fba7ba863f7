"""The simulated world's physics: one seeded state of arm, valve, magnet, string and fruit."""
