"""The paper's helicopter scenario (§4, Figures 2–3): config, scene, demo and viewer."""

from .config import ScenarioConfig, ScenarioError, default_path, load_config

__all__ = ["ScenarioConfig", "ScenarioError", "default_path", "load_config"]
