"""Measured properties of the kernels: smoothness, tables, and the study of the paper's claims."""

from __future__ import annotations

from .smoothness import Jump, Smoothness, jumps, smoothness
from .table import kernel_table, kernel_table_rows

__all__ = ["Jump", "Smoothness", "jumps", "kernel_table", "kernel_table_rows", "smoothness"]
