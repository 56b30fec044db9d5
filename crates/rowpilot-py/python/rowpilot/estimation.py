"""The row Kalman filter (thesis 3.4) for offline experiments."""
from ._rowpilot import RowFilter

__all__ = ["RowFilter"]
