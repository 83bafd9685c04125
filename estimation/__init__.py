"""Pure maths and vision: pad geometry, camera models, pose estimation, filters.

Nothing in this package does I/O; every function can be tested on one array.
"""
