"""The model floor: configuration, the system model's formulas, the action projection and layer,
the reward, the evaluation of a plan and the layouts -- pure functions and immutable values, no
state.  Everything above (environment, planner, agents, experiments) is built on these."""
