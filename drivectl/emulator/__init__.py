"""The drive and motor: what ``drivectl emulate`` plays and ``drivectl sim`` runs in-process."""
