"""Orchestration: the flight daemon, its command line and its evaluations."""
