"""SAGE: semantic-aware guided exploration as Zenoh-connected services.

The code lives in three folders that share this one import namespace: ``sage.common`` (what two or
more services use: schemas, codec, transport, runtime, config) is the top-level ``common/`` folder,
``sage.services`` (one package per service: core, adapter, config, manifest) is ``services/``, and the
rest of ``sage`` (command line, synchronous runner, evaluation, benchmarks) is this folder. setup.py
maps the names to the folders; an installed copy (a wheel, or the link tree of a strict editable
install) has them as ``sage/common`` and ``sage/services``.
"""

from pkgutil import extend_path

__version__ = "0.1.0"

# `python -m ...` and `python -c` put the current folder first on sys.path: run in a checkout, they import
# this folder as `sage`, which has no common/ or services/. extend_path adds the installed copy further down
# sys.path (the editable link tree, or a wheel), which has them.
__path__ = extend_path(__path__, __name__)
