"""The tanh row controller (thesis eq. 3.11) and its kinematic simulation (Figs. 6.1, 6.2)."""
from ._rowpilot import RowController

__all__ = ["RowController"]
