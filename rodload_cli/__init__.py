"""The `rodload` command line: the one place that wires `rodload`, `sim` and `scenarios`."""
