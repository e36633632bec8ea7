"""The evaluation harness (DESIGN.md section 7; thesis sections 4.4, 4.5 and chapter 5).

- :mod:`.judge`: one query against ground truth (both success definitions, SPL eq. 41, failure modes)
- :mod:`.success_region`: where success is possible (near a target, with a target in view)
- :mod:`.config`, :mod:`.episodes`: experiments as YAML (``configs/``), splits, seeded episodes
- :mod:`.episode`, :mod:`.oracle`, :mod:`.probes`: one episode in a worker, the ground-truth oracle,
  stage timing and per-track fused scores
- :mod:`.harness`, :mod:`.results`: parallel, resumable runs into ``results.jsonl`` and ``run.json``
- :mod:`.metrics`, :mod:`.report`: aggregation (eqs. 40 to 46, table 12) and the Markdown report
- :mod:`.cli`: ``sage eval run | report | list``
"""
