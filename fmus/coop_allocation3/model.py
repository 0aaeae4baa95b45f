"""The equations of ``CoopAllocation3``: those of fmus/coop_allocation/model.py (this folder binds N = 3)."""
from ..coop_allocation.model import *  # noqa: F401,F403
