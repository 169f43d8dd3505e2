"""The daemon: its per-sample path (``controller``) and the real-time shell (``daemon``)."""
