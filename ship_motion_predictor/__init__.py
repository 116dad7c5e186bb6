"""ship_motion_predictor: deterministic carrier pitch prediction from a bow wave probe.

Method: P. Kaplan, "A Study of Prediction Techniques for Aircraft Carrier Motions at Sea",
J. Hydronautics 3(3), 1969. Equation numbers in docstrings refer to that paper.

The pure core (every module at this level) imports numpy/scipy only; ROS 2 nodes live in
``ship_motion_predictor.nodes``.  Units are SI, axes REP-103 (x forward, y port, z up;
pitch positive bow-down) everywhere inside.
"""

__version__ = "0.1.0"
