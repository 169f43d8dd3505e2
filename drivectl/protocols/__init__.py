"""Drive protocols: pure, one module per protocol, behind ``base.DriveProtocol``."""
