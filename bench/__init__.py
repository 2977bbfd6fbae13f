"""Bench harness and command line."""
