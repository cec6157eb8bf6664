"""The engine that drives the piston: crank-train kinematics and forces, cylinder pressure, the bench's
excitation and its load.
"""
