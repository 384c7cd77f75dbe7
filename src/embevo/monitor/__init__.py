"""The monitor: listens to the radio and records everything (section 3)."""
