"""Experiments: the paper's reproduction, its figures, tables and report, and parameter sweeps."""
