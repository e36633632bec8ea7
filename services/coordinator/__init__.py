"""The coordinator: exploration maps, frontiers, value and relevance maps, fusion and the search tree.

``core.CoordinatorCore`` is the pure core (plain data in, commands out, time as an argument);
``adapter`` runs it as a Zenoh service. docs/concepts.md maps every thesis equation to its function.
"""
