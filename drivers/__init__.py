"""I/O with the outside world: the AR.Drone 2.0 and its built-in simulator."""
