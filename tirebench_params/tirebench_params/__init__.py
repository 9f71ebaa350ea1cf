"""tirebench_params: ROS 2 parameter files and value ranges, without ROS.

Modules:
    parameter_file  the ROS 2 parameter-file format read with rcl's value rules
                    (one-line errors naming the file and the key); ``--ros-args``
                    scanning; flat ↔ nested parameter names
    ranges          Range (allowed values with symbol and unit), ParameterError,
                    the checks every parameter record and node parameter uses
    node_parameter  NodeParameter (one node parameter: default, meaning, allowed
                    values, read-only) and ParameterTable (one node's parameters):
                    what the nodes declare and the launcher checks a launch with

Below both the bench model (:mod:`tirebench_model`) and the node layer
(:mod:`tirebench_node`), so that each reads parameters the same way without the
node layer importing any physics.
"""
