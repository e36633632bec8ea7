"""SAGE: semantic-aware guided exploration as Zenoh-connected services.

The code lives in three trees that share this one import namespace: ``sage.common`` (what two or
more services use: schemas, codec, transport, runtime, config), ``sage.services`` (one package per
service: core, adapter, config, manifest) and the rest of ``sage`` (command line, synchronous
runner, evaluation, benchmarks). ``sage/common`` and ``sage/services`` are links to the top-level
``common/`` and ``services/`` folders that the project layout fixes.
"""

__version__ = "0.1.0"
