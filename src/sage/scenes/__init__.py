"""The scene toolkit: procedural homes, object categories, importers and drawings of scenes.

Everything here writes or reads the scene format (:mod:`sage.common.scene`), the contract with the
simulator service; the simulator itself never imports this package.
"""
