"""piston/markers: the piston drawn for RViz2 and Foxglove (scene.py: geometry, cdr.py: the message bytes)."""
