"""The evaluation side: the only code that may read ground truth (``sim_robot.truth``, ``truth/``).

Experiments and benchmarks compare what the cell measured with what the simulator knows;
nothing that controls the robot imports this package (``tests/unit/test_layers.py``).
"""
