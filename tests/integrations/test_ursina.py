"""Ursina apps are Panda3D apps: ``attach(app)`` amplifies Ursina's lights (in a process
of its own, since Ursina makes its own ShowBase; offscreen on Mesa llvmpipe)."""

import json
import math
import subprocess
import sys

import pytest

SCRIPT = r"""
import json, math
from panda3d.core import loadPrcFileData
loadPrcFileData("", "load-display p3headlessgl\naudio-library-name null\nnotify-level error\n")
from ursina import Ursina, camera, color
from ursina.lights import PointLight
from lightamp.integrations.panda3d import attach

app = Ursina(window_type="offscreen", size=(96, 64), development_mode=False)
camera.position = (0, 0, -10)
ahead = PointLight(position=(0, 0, 0), color=color.rgb(0.2, 0.2, 0.2))
aside = PointLight(position=(4, 3, 0), color=color.rgb(0.1, 0.1, 0.1))
camera.look_at(ahead)                              # the lamp at the screen centre
amp = attach(app)
app.step()
lens = app.cam
gaze = app.render.getRelativeVector(lens, lens.node().getLens().getViewVector())  # Ursina: +Z
eye = lens.getPos(app.render)
angles = []
for p in amp.paths:
    v = p.getPos(app.render) - eye
    c = v.dot(gaze) / (v.length() * gaze.length())
    angles.append(math.degrees(math.acos(max(-1.0, min(1.0, c)))))
out = {"factor": amp.factor.tolist(), "angle": angles,
       "colour": [list(p.node().getColor()) for p in amp.paths],
       "x": [p.getPos(app.render).x for p in amp.paths]}
amp.detach()
out["restored"] = [list(p.node().getColor()) for p in amp.paths]
print(json.dumps(out))
"""


def test_attach_amplifies_an_ursina_apps_lights():
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    by_x = sorted(zip(out["x"], out["factor"], out["colour"], out["restored"], out["angle"],
                      strict=True))
    (_, f_ahead, c_ahead, r_ahead, a_ahead), (_, f_aside, _, r_aside, a_aside) = by_x
    assert a_ahead < 0.01 and 10 < a_aside < 80
    assert f_ahead == pytest.approx(2.0, abs=1e-6)              # at the screen centre
    s_f = math.tan(math.radians(7.5))
    assert f_aside == pytest.approx(1 + s_f / math.tan(math.radians(a_aside)), abs=1e-4)
    assert c_ahead[0] == pytest.approx(0.4, abs=1e-6)           # 0.2 × 2 written back
    assert r_ahead[0] == pytest.approx(0.2, abs=1e-6) and r_aside[0] == pytest.approx(0.1)
