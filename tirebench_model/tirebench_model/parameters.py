"""Bench parameter sets: the typed record, the validating loader, the YAML files.

A parameter set describes one tire–roller bench (docs/model.md §1) and the friction
model the plant uses (§3, §7); parameter sets are ROS 2 parameter files, so the
nodes take the very same file with ``--ros-args --params-file``.  This module is
where callers import them from; the parts are

=============================  ===============================================================
:mod:`.parameter_records`      :class:`BenchParameters`, :class:`FrictionParameters`, the motor
                               note (:data:`NON_CONSERVATIVE_MOTOR_NOTE`)
:mod:`.parameter_loading`      files and mappings → records, every value validated
                               (:class:`ParameterError` names key, value and allowed range)
:mod:`.parameter_set_files`    the shipped sets and friction presets, by name or path
=============================  ===============================================================

and each friction family's record lives with its models (:mod:`.friction`).
"""

from __future__ import annotations

from tirebench_params.parameter_file import ROS_BUILTIN_PARAMETERS as ROS_BUILTIN_PARAMETERS
from tirebench_params.parameter_file import flatten_mapping as flatten_mapping
from tirebench_params.parameter_file import unflatten_mapping as unflatten_mapping
from tirebench_params.ranges import ParameterError as ParameterError
from tirebench_params.ranges import ParameterWarning as ParameterWarning

from .friction.lugre import LOAD_DISTRIBUTIONS as LOAD_DISTRIBUTIONS
from .friction.lugre import LuGreParameters as LuGreParameters
from .friction.static_maps import BurckhardtParameters as BurckhardtParameters
from .friction.static_maps import MagicFormulaParameters as MagicFormulaParameters
from .parameter_loading import friction_parameters_from_mapping as friction_parameters_from_mapping
from .parameter_loading import load_friction_preset as load_friction_preset
from .parameter_loading import load_parameter_set as load_parameter_set
from .parameter_loading import parameter_set_from_text as parameter_set_from_text
from .parameter_loading import parameters_from_mapping as parameters_from_mapping
from .parameter_loading import parameters_to_mapping as parameters_to_mapping
from .parameter_records import FRICTION_MODELS as FRICTION_MODELS
from .parameter_records import NON_CONSERVATIVE_MOTOR_NOTE as NON_CONSERVATIVE_MOTOR_NOTE
from .parameter_records import BenchParameters as BenchParameters
from .parameter_records import FrictionParameters as FrictionParameters
from .parameter_set_files import available_friction_presets as available_friction_presets
from .parameter_set_files import available_parameter_sets as available_parameter_sets
from .parameter_set_files import parameter_set_file as parameter_set_file
from .parameter_set_files import parameter_set_path as parameter_set_path
