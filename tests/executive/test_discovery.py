"""Node-type discovery: every behaviours module imports, and none loads a heavy library."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("open3d", "mujoco", "zenoh", "cv2")

PROBE = f"""
import json, sys
from executive.discovery import load_node_types
specs = load_node_types()
print(json.dumps({{"types": len(specs), "heavy": [m for m in {HEAVY!r} if m in sys.modules]}}))
"""


def test_discovering_node_types_imports_no_simulator_vision_or_network_library() -> None:
    out = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60, check=True
    )
    found = json.loads(out.stdout)
    assert found["types"] > 20
    assert found["heavy"] == []
