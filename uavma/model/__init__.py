"""The system model: the configuration and its validation, the system's constants, the paper's
formulas (physics, propulsion), the reward, the evaluation of a plan and the layouts.

Pure functions and immutable values, no state; every package above (solvers, action layers,
environment, Planner, experiments) is built on these."""
