"""
Reproduction of section VI of Maciejewski & Klein (1988): paths, simulation, figures.

``python -m singular_filter.tools.reproduction`` (executable ``reproduce_paper``) runs it all.
"""
