"""The robots as separate processes on a real MQTT broker: the world process
(`world`), the monitor process (`monitor`) and the driver that starts them all
(`launcher`); each robot process is `robot.process`, born from its birth record
(`radio.birth`), and everything on the broker is `radio.wire`'s."""


class ProcessError(RuntimeError):
    """A process run that cannot go on; the message is one line."""
