"""The quadcosim command line.

Imports: every layer of ``cosim`` (it is the top one); it computes nothing itself.
"""
