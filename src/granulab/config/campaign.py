"""The campaign spec: a base run spec and the overrides of each run (a parameter sweep)."""

from __future__ import annotations

from typing import Annotated, Optional, Union

from pydantic import Field, model_validator

from .base import _Spec, _validate


class CampaignSpec(_Spec):
    """A campaign: one base run spec and the overrides of each run (a parameter sweep)."""

    base: Union[str, dict] = Field(description="the base run spec: a file (relative to the campaign file) or a table")
    folder: str = Field("results/campaign", description="campaign folder, relative to the current directory (by "
                        "default under results/, as runs are)")
    set: dict = Field(default_factory=dict, description="dotted spec key → value applied to every run (not in the names)")
    grid: dict[str, list] = Field(default_factory=dict, description="dotted spec key → values: every combination is a run")
    runs: list[dict] = Field(default_factory=list, description="explicit runs, each a table of dotted key → value "
                                                               "(combined with every grid point)")
    workers: Optional[Annotated[int, Field(ge=1)]] = Field(None, description="runs at the same time (local processes "
                                                                            "or Dask tasks; default 2, at most the cores)")
    threads_per_run: Optional[Annotated[int, Field(ge=1)]] = Field(None, description="numba threads of each run (default: "
                                                                                     "the cores shared by the workers)")
    scheduler: Optional[str] = Field(None, description="Dask scheduler address (tcp://host:port); none: a local process pool")

    @model_validator(mode="after")
    def _something_to_run(self):
        for key, values in self.grid.items():
            if not values:
                raise ValueError(f"grid key {key!r} has no values")
        return self


def campaign_spec(data: dict, where: str | None = None) -> CampaignSpec:
    """Validate a campaign dict; a bad value is a SpecError naming its key."""
    return _validate(CampaignSpec, data, where)
