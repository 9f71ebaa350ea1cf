"""tirebench_plant: the bench on the ROS graph.

Modules:
    plant_node        the simulated bench (``ros2 run tirebench_plant plant_node``)
    driver_node       the real bench's driver (``ros2 run tirebench_plant driver_node``)
    device_simulator  the device firmware model behind a pseudo-terminal (``tirebench device-sim``)
    plant_report      BenchSample → PlantState, the plant diagnostic

The physics is :mod:`tirebench_model` and the driver's logic
:mod:`tirebench_hardware`, both without ROS; this package joins them to the
node layer (:mod:`tirebench_node`).
"""
