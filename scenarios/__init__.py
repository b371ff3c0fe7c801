"""Scenario files, the sweep runner and the validation study."""
