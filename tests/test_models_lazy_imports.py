"""A warm one-shot run imports no more than it needs: trimesh (~0.5 s to import) stays out."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from sipcc_drake.grasp.case import GraspCase, prepare_case

REPO = Path(__file__).resolve().parents[1]

_CASE = dict(object="sphere", start="close", cloud_res=0.004, sdf_res=0.004)

_WARM = """
import json, sys
from sipcc_drake.grasp.case import GraspCase, prepare_case
case = prepare_case(GraspCase(**json.loads(sys.argv[1])), cache_dir=sys.argv[2])
print(json.dumps({"trimesh": "trimesh" in sys.modules, "points": len(case.setup.cloud_W),
                  "sdfs": len(case.setup.sdfs)}))
"""


def test_warm_prepare_case_does_not_import_trimesh(tmp_path):
    """With the geometry cache filled, prepare_case in a fresh process never imports trimesh."""
    cache = tmp_path / "cache"
    cold = prepare_case(GraspCase(**_CASE), cache_dir=cache)  # fills the cache (this process)
    done = subprocess.run(
        [sys.executable, "-c", _WARM, json.dumps(_CASE), str(cache)],
        cwd=REPO, capture_output=True, text=True, timeout=120, check=True,
    )
    warm = json.loads(done.stdout.strip().splitlines()[-1])
    assert warm == {"trimesh": False, "points": len(cold.setup.cloud_W), "sdfs": len(cold.setup.sdfs)}
