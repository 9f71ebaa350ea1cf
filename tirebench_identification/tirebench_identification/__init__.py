"""tirebench_identification: friction identification and bench calibration from recorded runs.

The bench exists to test the thesis's hypothesis — a good description of
tire–road friction does not need a complex dynamic model — and this package
answers it from bags: it fits the friction models of docs/model.md §3 to recorded
runs, calibrates the bench, and compares the models on held-out runs.

ROS-free library (no rclpy), modules:

=======================  =====================================================
``run_data``             a bag's plant states as arrays (:func:`load_run`)
``friction_replay``      friction models replayed along a recorded s(t), ω1(t)
``linear_recurrence``    the decaying recurrence the replay solves, vectorised
``friction_observation`` the measured μ, and the same measurement of a model's μ
``quasi_static``         quasi-static μ–λ points from slow sweeps
``model_parameters``     what a fit adjusts; bounds; start values
``least_squares``        bounded least squares with covariance (Jacobian, s², τ)
``friction_fit``         static and dynamic fits, validation of a model on a run
``residual_diagnostics`` runs test, autocorrelation, binned residual means vs λ
``calibration_fit``      R, L; K_f, K_m, B; I2, C_ax, B2 from the procedures
``model_comparison``     every model fitted and validated; the verdict
``model_comparison_report`` report.md, figures, fitted parameter files
``plots``                the figures
``parameter_set_writer`` fitted benches as the parameter sets the nodes load
``procedures``           the test procedures (``procedures/*.yaml``)
``simulated_runs``       the procedures on the simulated bench
``sensors``              what the real sensors would have recorded of a run
``bag_export``           a run written as a bag, as the recorder would
``simulated_study``      a set of simulated bags of every procedure (examples, docs)
``fit_cli``, ``calibrate_cli``, ``compare_cli``, ``cli_common``
                         ``tirebench fit``, ``tirebench calibrate``, ``tirebench compare``
=======================  =====================================================

docs/identification.md describes the procedures, the assumptions of each fit and
the recovery tolerances measured on the simulated bench.
"""
