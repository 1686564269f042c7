"""Rotor faults: their schedule and its kernel (schedule.py), and whether a wrench stays attainable with faulty
rotors (feasibility.py, a linear program)."""
