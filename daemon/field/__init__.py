"""Field tools: print the pad, calibrate the bottom camera, tune the colour thresholds."""
