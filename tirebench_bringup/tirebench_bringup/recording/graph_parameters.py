"""What the running nodes say about the run, read through their parameter services.

Two questions, each asked without blocking (one :meth:`step` per discovery tick,
the answer taken when it is in):

- the controller's kind, gains and friction map (:class:`ControllerParameterFetch`
  of ``gains_from``), which become the run metadata's ``controller`` and
  ``gains`` — the effective gains: the library's defaults with the node's
  overrides (:func:`effective_gains`);
- without a configuration from the launcher (``tirebench record``), every
  parameter of the bench nodes (:class:`NodeParameterFetch` of plant or driver,
  trajectory, controller), which become the run's effective configuration
  (:func:`add_node_parameters`).
"""

from __future__ import annotations

import dataclasses
import time

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future

from tirebench_control.controller_registry import controller_kinds, gains_for

#: The source the recorder names for a configuration it read itself.
CONFIGURATION_SOURCE = "read from the bench nodes' parameter services by the recorder"


class NodeParameterFetch:
    """Every parameter of one node, read through its parameter services without blocking
    (:meth:`step` once per discovery tick; ``values`` is set when done)."""

    def __init__(self, node: Node, target: str) -> None:
        self.node, self.target = node, target
        self.lister = node.create_client(ListParameters, f"{target}/list_parameters")
        self.getter = node.create_client(GetParameters, f"{target}/get_parameters")
        self.future: Future | None = None
        self.sent = 0.0
        self.names: list[str] = []
        self.values: dict[str, object] | None = None

    #: A request unanswered this long is sent again [s]: a server that has matched the
    #: request but not yet the response channel drops its answer (DDS discovery per endpoint).
    RETRY = 2.0

    def step(self) -> bool:
        """Advance; True once the values are in (the clients are then destroyed)."""
        if self.values is not None:
            return True
        now = time.monotonic()
        if self.future is not None and not self.future.done() and now - self.sent > self.RETRY:
            self.future.cancel()
            self.future, self.names = None, []
        if self.future is None:
            if self.lister.service_is_ready() and self.getter.service_is_ready():
                self.future, self.sent = self.lister.call_async(ListParameters.Request()), now
        elif not self.names and self.future.done():
            self.names = list(self.future.result().result.names) or ["use_sim_time"]
            self.future, self.sent = (
                self.getter.call_async(GetParameters.Request(names=self.names)),
                now,
            )
        elif self.names and self.future.done():
            self.values = {
                name: parameter_value_to_python(value)
                for name, value in zip(self.names, self.future.result().values, strict=True)
            }
            self.node.destroy_client(self.lister)
            self.node.destroy_client(self.getter)
            return True
        return False


class ControllerParameterFetch:
    """The controller node's ``controller``, ``gains.*`` and ``friction_map.*`` parameters,
    through rclpy's parameter client (:meth:`step` once per discovery tick)."""

    def __init__(self, node: Node, target: str) -> None:
        self.target = target
        self.client = AsyncParameterClient(node, target)
        self.future: Future | None = None
        self.names: list[str] = []

    def step(self) -> dict[str, object] | None:
        """Advance; the values once they are in (then never again: the caller is done)."""
        client = self.client
        if self.future is None:
            if client.services_are_ready():
                self.future = client.list_parameters(prefixes=["gains", "friction_map"], depth=0)
            return None
        if not self.future.done():
            return None
        answer = self.future.result()
        if not self.names:  # the list came: now the values, "controller" included
            self.names = ["controller", *answer.result.names]
            self.future = client.get_parameters(self.names)
            return None
        return {
            name: parameter_value_to_python(value)
            for name, value in zip(self.names, answer.values, strict=True)
        }


def effective_gains(kind: str, values: dict[str, object]) -> dict[str, object]:
    """The gains a controller of ``kind`` runs with: the library's defaults with the node's
    ``gains.*`` overrides, and its ``friction_map.*`` under ``friction_map``."""
    overrides = {k[len("gains.") :]: v for k, v in values.items() if k.startswith("gains.")}
    friction_map = {
        k[len("friction_map.") :]: v for k, v in values.items() if k.startswith("friction_map.")
    }
    effective: dict[str, object] = dict(overrides)
    try:
        # a kind the node did not name reads as the backstepping law's gains
        known = kind if kind in controller_kinds() else "backstepping"
        effective = dataclasses.asdict(gains_for(known, overrides))
    except Exception:  # noqa: BLE001 (metadata only: keep what the node said)
        pass
    if friction_map:
        effective["friction_map"] = friction_map
    return effective


def configuration_base() -> dict[str, object]:
    """The effective configuration before the first node's parameters are in."""
    return {"source": CONFIGURATION_SOURCE, "nodes": {}}


def add_node_parameters(
    configuration: dict[str, object], node_name: str, values: dict[str, object]
) -> None:
    """Enter one bench node's parameters into the run's effective configuration: under
    ``nodes`` (the driver's as the plant's), with the plant kind, mode and period of the plant
    or driver and the maneuver of the trajectory node."""
    values = {k: v for k, v in sorted(values.items())}
    key = "plant" if node_name == "driver" else node_name
    nodes = configuration["nodes"]
    assert isinstance(nodes, dict)  # a configuration the recorder reads itself has its nodes
    nodes[key] = values
    if key == "plant":
        configuration["plant"] = {
            "kind": "driver" if node_name == "driver" else "simulated",
            **({"device": values.get("device")} if node_name == "driver" else {}),
        }
        configuration["mode"] = values.get("mode", "hardware" if node_name == "driver" else "?")
        configuration["control_period"] = values.get("control_period")
    if key == "trajectory":
        configuration["maneuver"] = {
            "name": values.get("maneuver"),
            "set": values.get("maneuver_set", ""),
        }
