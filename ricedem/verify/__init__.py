"""`ricedem verify`: analytical single-contact benchmarks (Chung & Ooi 2011 and more)."""
from .cases import CASES, Row, run_all

__all__ = ["CASES", "Row", "run_all"]
