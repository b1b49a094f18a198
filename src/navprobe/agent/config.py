"""The agent's settings, with every default of the paper's configuration in one place."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Ablation = Literal["full", "no_task_state", "no_ekm", "no_retrieval_no_ekm", "full_graph"]
ABLATIONS: tuple[str, ...] = (
    "full",
    "no_task_state",
    "no_ekm",
    "no_retrieval_no_ekm",
    "full_graph",
)


class AgentConfig(BaseModel):
    """Decision-cycle limits (spec section 1) and the ablation (spec section 8)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    ablation: Ablation = "full"
    max_decisions: int = Field(40, ge=1)
    max_actions: int = Field(500, ge=1)
    r_max: int = Field(6, ge=0)  # retrieval rounds per decision
    max_evidence_images: int = Field(12, ge=1)  # images attached per retrieval round
    max_preparations: int = Field(2, ge=1)  # skill choices per decision that fail to ground
    max_backtracks: int = Field(2, ge=0)  # planning-viewpoint switches per decision
    move_max_actions: int = Field(100, ge=1)
    # VerticalMove's climb after its approach (agent/stairs.py); metres, actions
    stair_step_m: float = Field(0.75, gt=0.0)  # length of one move along the flight
    stair_slope: float = Field(0.7, gt=0.0)  # rise per run assumed before it is measured
    stair_move_actions: int = Field(24, ge=1)  # actions of one stair move at most
    stair_max_actions: int = Field(120, ge=1)  # actions of the whole climb at most
    detector_threshold: float = Field(0.6, ge=0.0, le=1.0)
    detector_seed: int = 0
    index_geometry: bool = False  # metric geometry in the memory index (the authors' has none)

    @property
    def retrieval(self) -> bool:
        return self.ablation not in ("no_retrieval_no_ekm", "full_graph")

    @property
    def ekm(self) -> bool:
        return self.ablation in ("full", "no_task_state")

    @property
    def task_state(self) -> bool:
        return self.ablation != "no_task_state"
