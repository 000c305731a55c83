"""The environment: one slot's transition (:mod:`~uavma.env.mission`), the Gymnasium environment
``uavma/CovertWPT-v0`` (:mod:`~uavma.env.covert_wpt`), K missions as one batched vector
environment (:mod:`~uavma.env.vector`) and one evaluation path for every policy
(:mod:`~uavma.env.rollout`)."""

from uavma.env.covert_wpt import ENV_ID, CovertWPTEnv
from uavma.env.mission import observation_dim
from uavma.env.vector import CovertWPTVectorEnv

__all__ = ["ENV_ID", "CovertWPTEnv", "CovertWPTVectorEnv", "observation_dim"]
