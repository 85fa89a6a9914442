"""mobman-mj: a physics testbed for motion/force control of wheeled mobile manipulators.

MuJoCo simulates the true plant; Pinocchio holds the nominal model the
controllers use. See the README for the data flow of one control step.
"""

__version__ = "0.1.0"
