"""Ground truth for rodload: rod simulators, the virtual stereo rig and its renderer."""
