"""Light amplification inside other engines: Panda3D (and Ursina on it) and pygfx.

Each integration imports only :mod:`lightamp.core` and its engine, which is an optional
extra (``pip install lightamp[panda3d]`` / ``lightamp[pygfx]``); import the submodule you
need (``lightamp.integrations.panda3d``), this package imports neither engine.
"""
