"""Report section ``motion``: axial against free swimming (issue 16; :mod:`rodsim.campaign.motion`)."""

from __future__ import annotations

from .section import Section

__all__ = ["section"]


def section(rows, *, records, campaign) -> Section:
    """The ``## Axial against free swimming`` section and its figure specs."""
    from ..motion import motion_section

    s = Section()
    motion_section(rows, records, campaign, s.lines, s.figures)
    return s
