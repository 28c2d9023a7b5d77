"""The paper's helicopter scenario (§4, Figures 2–3): config, scene, demo and viewer.

- :func:`load_config` reads a scenario TOML over the defaults (listed in ``helicopter.toml``);
- :func:`run_demo` writes figure3.png, helicopter.mp4, metrics.csv and metrics.png;
- :func:`run_viewer` opens the interactive window (raises :class:`NoDisplayError`
  without a display).
"""

from .config import ScenarioConfig, ScenarioError, default_path, load_config
from .demo import run_demo
from .scenario import HelicopterScenario, build_scenario
from .viewer_app import NoDisplayError, run_viewer

__all__ = ["HelicopterScenario", "NoDisplayError", "ScenarioConfig", "ScenarioError",
           "build_scenario", "default_path", "load_config", "run_demo", "run_viewer"]
