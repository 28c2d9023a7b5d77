"""Outputs: where frames go and the poses that come back with them (an OpenXR headset).

Each output lives in its own subpackage; :mod:`lightamp.outputs.openxr` needs the optional
extra ``lightamp[xr]`` (pyopenxr) only when a session is opened.
"""
