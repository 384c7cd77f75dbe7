"""The embedded side of ONE robot: sensor module, motor drive, navigation control,
supervisor and evolutionary control, talking to the world only through its sensors,
its motors and its radio. Nothing here imports `embevo.world`."""
