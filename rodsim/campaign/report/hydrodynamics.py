"""Report section ``hydrodynamics``: RFT against SBT, and which error dominates (issue 13;
:mod:`rodsim.campaign.hydrodynamics`)."""

from __future__ import annotations

from .section import Section

__all__ = ["section"]


def section(rows, *, records, campaign) -> Section:
    """The ``## Hydrodynamics: RFT against SBT`` section and its figure specs."""
    from ..hydrodynamics import augment_rows
    from ..hydrodynamics import section as hydro_section

    s = Section()
    s.lines, _ = hydro_section(augment_rows(rows, records), figures=s.figures)
    return s
