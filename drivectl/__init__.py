"""drivectl: a SocketCAN daemon that closes a motor drive's velocity loop adaptively."""

__version__ = "0.1.0"
