"""tirebench_plant: the bench on the ROS graph.

Modules:
    plant_node         the simulated bench (``ros2 run tirebench_plant plant_node``)
    simulated_plant    its step logic without ROS: safety, admission, physics, step clock
    plant_parameters   its own ROS parameters and their runtime changes
    driver_node        the real bench's driver (``ros2 run tirebench_plant driver_node``)
    driver_parameters  its own ROS parameters
    device_simulator   the device firmware model behind a pseudo-terminal (``tirebench device-sim``)
    bench_parameters   the bench set as ROS parameters, for every bench node
    plant_report       BenchSample → PlantState, the plant diagnostic

The physics is :mod:`tirebench_model` and the driver's logic
:mod:`tirebench_hardware`, both without ROS; this package joins them to the
node layer (:mod:`tirebench_node`).
"""
