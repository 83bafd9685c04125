"""Built-in AR.Drone 2.0 simulator: the real protocol on loopback over a rendered ship, sea and pad."""
