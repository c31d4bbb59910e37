"""Developer tools: the benchmark.

Imports: ``cosim.run`` and below, the C laws' binding (the bench's core variant).
"""
