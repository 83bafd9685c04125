"""asyncio driver for the Parrot AR.Drone 2.0 (SDK 2.0 wire protocol, SPEC §4)."""
