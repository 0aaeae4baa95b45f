"""The equations of ``CoopAllocation4``: those of fmus/coop_allocation/model.py (this folder binds N = 4)."""
from ..coop_allocation.model import *  # noqa: F401,F403
