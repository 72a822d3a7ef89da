"""Seed 002 sec. III-A: localisation from the rendered ``table_cam`` (EGL, in a subprocess as in
``tests/experiments/test_headless_gl.py``: ``MUJOCO_GL`` decides mujoco's GL library at import), the
clutter rejection, a noisy camera, and the full assembly (vision -> contact -> pose adjustment)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lfd_torch.vision.localize import CameraNoise, pixel_to_plane, project_points

ROOT = Path(__file__).resolve().parents[2]


def _run(script: str, timeout: int = 300) -> dict:
    env = dict(os.environ)
    env["MUJOCO_GL"] = "egl"
    env.pop("PYOPENGL_PLATFORM", None)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["OMP_NUM_THREADS"] = "1"
    p = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=timeout, cwd=ROOT
    )
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_pixel_to_plane_inverts_project_points():
    k = np.array([[659.0, 0, 320], [0, 659.0, 240], [0, 0, 1]])
    t = np.eye(4)
    t[:3, 3] = (0.5, 0.0, 0.458)
    pts = np.column_stack(
        [np.random.default_rng(0).uniform(0.4, 0.6, 20), np.linspace(-0.1, 0.1, 20), np.full(20, 0.0004)]
    )
    uv = project_points(pts, k, t)
    np.testing.assert_allclose(pixel_to_plane(uv, k, t, 0.0004), pts, atol=1e-12)
    with pytest.raises(ValueError, match="does not meet the plane"):
        pixel_to_plane(uv, k, t, 1.0)  # a plane behind the camera


def test_camera_noise_changes_the_image_and_rejects_bad_settings():
    img = np.full((8, 8, 3), 128, np.uint8)
    out = CameraNoise(pixel_sigma=5.0, blur_sigma=1.0, gain=0.5).apply(img, np.random.default_rng(0))
    assert out.dtype == np.uint8 and abs(float(out.mean()) - 64.0) < 3.0 and out.std() > 1.0
    with pytest.raises(ValueError, match="gain"):
        CameraNoise(gain=0.0)


_LOCALISE = r"""
import json, logging
import numpy as np
logging.disable(logging.WARNING)
import sys
sys.path.insert(0, "experiments")
from vision_localisation import measure
from lfd_torch.vision.localize import CameraNoise
noise = None if {noisy} == 0 else CameraNoise(pixel_sigma=12.0, blur_sigma=1.5, gain=0.7, offset=-10.0)
print(json.dumps(measure({n}, {nd}, noise, seed=7)))
"""


def test_localisation_error_is_far_below_the_lead_in_over_random_base_positions():
    r = _run(_LOCALISE.format(n=20, nd=0, noisy=0))
    assert r["found"] == 20
    assert r["error_mm"]["max"] < 0.5  # lead-in 1.5 mm, trained start offsets up to 2 mm


def test_clutter_of_identical_discs_needs_the_latch_check_and_still_finds_the_base():
    r = _run(_LOCALISE.format(n=12, nd=6, noisy=0))
    assert r["found"] == 12 and r["error_mm"]["max"] < 0.5
    assert r["first_pick_wrong"] >= 1  # the strongest circle alone would have been a distractor


def test_noisy_camera_still_localises_within_the_lead_in():
    clean = _run(_LOCALISE.format(n=12, nd=6, noisy=0))
    noisy = _run(_LOCALISE.format(n=12, nd=6, noisy=1))
    assert noisy["found"] == 12 and noisy["error_mm"]["max"] < 1.5
    assert noisy["error_mm"]["mean"] > clean["error_mm"]["mean"]  # the noise costs accuracy


_ASSEMBLY = r"""
import json, logging, sys
import numpy as np
logging.disable(logging.WARNING)
from lfd_torch.sim.tasks.snap_fit import resolved_rate_action
from lfd_torch.sim.tasks import SnapFitEnv
from lfd_torch.vision.camera import TableCamera
from lfd_torch.vision.approach import full_assembly
env = SnapFitEnv(n_distractors=4)
cam = TableCamera(env, backend="egl")
out = []
for i, (dx, dy) in enumerate([(0.02, -0.015), (-0.025, 0.01), (0.0, 0.025)]):
    b = env._fixture_pos0 + np.array([dx, dy, 0.0])
    r = full_assembly(env, cam, lambda o: resolved_rate_action(env, 0.002), seed=i, base_position=b,
                      start_position=np.array([0.42, 0.12, 0.2]))
    out.append({k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in r.items()
                if k in ("success", "steps", "failure_reason", "total_sim_time", "reach_ok")}
               | {"fired": bool(r["contact_switch"]["fired"]),
                  "error_mm": float(np.linalg.norm(r["error"]) * 1e3)})
cam.close()
print(json.dumps(out))
"""


def test_full_assembly_from_afar_reaches_contact_at_the_estimated_base_and_can_latch():
    """Vision -> reach -> contact switch works at every moved base; the scripted resolved-rate
    adjustment (not a learned skill) then latched 1 of the 3 when this was written (5 steps), the
    other two ended in excessive_force: at least one full chain must complete."""
    out = _run(_ASSEMBLY)
    for r in out:
        assert r["reach_ok"] and r["fired"] and r["error_mm"] < 0.5, r
        assert r["failure_reason"] != "approach_failed", r
    assert any(r["success"] for r in out), out
