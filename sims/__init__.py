"""Simulation harness, scenarios, reports and the command-line interface."""
