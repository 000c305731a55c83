"""Learning from the optimum: the global Planner's value tables as the expert of any layout, and the
policies that imitate it (behaviour cloning, DAgger; docs/generalization.md)."""

from uavma.imitation.dataset import ExpertData, expert_data, training_layout
from uavma.imitation.expert import Expert
from uavma.imitation.learner import ImitationHP, imitate

__all__ = ["Expert", "ExpertData", "ImitationHP", "expert_data", "imitate", "training_layout"]
