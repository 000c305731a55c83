"""Learning from the optimum: the global Planner's value tables as the expert of any layout, and the
policies that imitate it (behaviour cloning, DAgger) or plan over a learned model of its slot values
(docs/generalization.md)."""

from uavma.imitation.dataset import ExpertData, expert_data, training_layout
from uavma.imitation.expert import Expert
from uavma.imitation.learner import ImitationHP, imitate
from uavma.imitation.slot_model import SlotModel, SlotModelHP, fit_slot_model, load_slot_policy

__all__ = ["Expert", "ExpertData", "ImitationHP", "SlotModel", "SlotModelHP", "expert_data", "fit_slot_model",
           "imitate", "load_slot_policy", "training_layout"]
