"""One co-simulation from configuration to run folder.

Imports: ``cosim.master`` and below; knows no robot.
"""
