"""app: the operator station (teleop controller, API, viser view, recorder, command line)."""
