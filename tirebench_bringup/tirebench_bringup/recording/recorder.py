"""The recorder's logic: which topics to subscribe, what each message does, when to stop.

:class:`Recorder` works on a node it is given (rclpy objects passed in, so it
can be tested in-process); :mod:`tirebench_bringup.recorder_node` runs it.  Each
message taken is counted (per topic, by step number), written to the bag
(:class:`~tirebench_bringup.recording.session.BagSession`) with its receive time
and its own stamp, and read for what the recorder needs of it: the run identity
(``run_id``), the maneuver's end (the Reference with ``done``), the launcher's
verdict, the verdict's flags (:mod:`~tirebench_bringup.recording.run_verdict`)
and the parameter changes (:mod:`~tirebench_bringup.recording.parameter_changes`).
"""

from __future__ import annotations

import secrets
import time
from collections.abc import Callable, Sequence

import yaml
from rclpy.node import Node
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo

from tirebench_bag import DefinitionNotFound, ReceptionCounts, full_definition_text, message_class
from tirebench_bringup.recording.graph_parameters import (
    ControllerParameterFetch,
    NodeParameterFetch,
    add_node_parameters,
    configuration_base,
    effective_gains,
)
from tirebench_bringup.recording.parameter_changes import ParameterChangeLog
from tirebench_bringup.recording.run_verdict import RunJudgement, verdict_from_message
from tirebench_bringup.recording.session import BagSession
from tirebench_bringup.recording.settings import RecorderSettings
from tirebench_bringup.recording.topic import PLANT_STATE_TYPE, RecordedTopic, subscription_qos
from tirebench_node import topic_names
from tirebench_node.matched_publishers import matched_line
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter

NAMESPACE = "/" + topic_names.NAMESPACE
VERDICT_TYPE = topic_names.RUN_VERDICT_TYPE
#: The bench nodes whose parameters are the run's configuration when no launcher gives one.
CONFIGURATION_NODES = ("plant", "driver", "trajectory", "controller")


class Recorder:
    """The recorder node's logic (rclpy objects passed in, so it can be tested in-process)."""

    def __init__(self, node: Node, settings: RecorderSettings) -> None:
        self.node = node
        self.settings = settings
        self.counts = ReceptionCounts()
        self.topics: dict[str, RecordedTopic] = {}
        self.closed_by = "end"
        self.done_step: int | None = None
        self.done_time: float | None = None
        self.judgement = RunJudgement()
        self.last_progress = 0.0  # monotonic time of the last step-numbered message
        self.run_id = int(settings.run.run_id, 16) if settings.run.run_id else None
        if not settings.run.run_id:
            # No run identity given: until the plant's state names its run (_learn_run), this
            # recording is its own, so its files still show they belong together (the loader
            # refuses files without one beside others).
            settings.run.run_id = secrets.token_hex(8)
        self.session = BagSession(settings)
        self.writer = self.session.writer
        self.wanted = [self._resolve(t) for t in settings.topics]
        self.known_types = self._known_types()
        self._hand_taken = ManualTakeGroup()
        self._last_flush = time.monotonic()
        self._controller_fetch: ControllerParameterFetch | None = None
        self._controller_done = False
        self.parameter_changes = ParameterChangeLog()
        # Without a configuration from the launcher (`tirebench record`), the bench nodes'
        # own parameters are the effective configuration: read them when they appear.
        self._configuration_fetches = (
            []
            if settings.run.configuration
            else [NodeParameterFetch(node, f"{NAMESPACE}/{name}") for name in CONFIGURATION_NODES]
        )
        self.discover()

    # -- topics -------------------------------------------------------------
    def _known_types(self) -> dict[str, str]:
        """Topic → type for the tirebench graph's topics (subscribed before any publisher
        exists)."""
        known = {
            topic_names.CLOCK: topic_names.CLOCK_TYPE,
            topic_names.DIAGNOSTICS: topic_names.DIAGNOSTICS_TYPE,
            self._resolve(topic_names.RUN_VERDICT): VERDICT_TYPE,
        }
        for topic, type_name in topic_names.TOPIC_TYPES.items():
            known[self._resolve(topic)] = type_name
        return known

    def _resolve(self, topic: str) -> str:
        if topic.startswith("/"):
            return topic
        namespace = self.node.get_namespace().rstrip("/")
        return f"{namespace}/{topic}"

    def discover(self) -> None:
        """Subscribe to wanted topics (known types at once, others when a publisher appears);
        log every change in the number of publishers each subscription has matched."""
        for topic in self.topics.values():
            if topic.subscription is None:
                continue
            matched = topic.subscription.get_publisher_count()
            if matched != topic.matched:
                topic.matched = matched
                self.node.get_logger().info(matched_line(topic.name, matched))
        self._fetch_controller_parameters()
        self._fetch_configuration()
        types = dict(self.node.get_topic_names_and_types())
        if self.settings.all_topics:
            candidates = [t for t in types if t not in self.settings.exclude_topics]
        else:
            candidates = self.wanted
        for name in candidates:
            if name in self.topics:
                continue
            known = self.known_types.get(name)
            if known is not None:
                self._subscribe(name, known, None)
                continue
            publishers = self.node.get_publishers_info_by_topic(name) if name in types else []
            if publishers:
                self._subscribe(name, types[name][0], publishers)

    def _subscribe(
        self, name: str, type_name: str, publishers: Sequence[TopicEndpointInfo] | None
    ) -> None:
        """Subscribe ``name``; with ``publishers`` None (a known type, no publisher yet) the QoS is
        the bench's (RELIABLE, VOLATILE) and the topic enters the bag with its first message."""
        try:
            topic_class = message_class(type_name)
            definition = full_definition_text(type_name)
        except (ImportError, AttributeError, DefinitionNotFound, ValueError) as error:
            self.node.get_logger().error(
                f"not recording {name}: type {type_name} is not available here ({error})"
            )
            self.topics[name] = RecordedTopic(name, type_name, None, definition="")
            return
        depth = self.settings.history_depth
        qos, reliable = subscription_qos(publishers or [], depth)
        topic = RecordedTopic(name, type_name, None, definition=definition)
        topic.read_fields()
        topic.events = self.judgement.event_reader(type_name, definition)
        if publishers:
            self._add_to_bag(topic, publishers)
        self.counts.topic(name)
        topic.record = self._recorder_for(topic)
        topic.subscription = self.node.create_subscription(
            topic_class, name, topic.record, qos, raw=True, callback_group=self._hand_taken
        )
        self.topics[name] = topic
        self.node.get_logger().info(
            f"recording {name} [{type_name}] ({'reliable' if reliable else 'best effort'}, "
            f"{'keep all' if depth == 0 else f'keep last {depth}'})"
        )

    def _add_to_bag(self, topic: RecordedTopic, publishers: Sequence[TopicEndpointInfo]) -> int:
        """Register the topic in the bag with the QoS and type hash its publishers offer; its id."""
        topic.bag_id = self.session.add_topic(
            topic.name, topic.type_name, topic.definition, publishers
        )
        return topic.bag_id

    # -- what the nodes say about the run -------------------------------------
    def _fetch_configuration(self) -> None:
        """Record the nodes' parameters as the run's configuration, each as it comes in."""
        done = [f for f in self._configuration_fetches if f.step()]
        if not done:
            return
        self._configuration_fetches = [f for f in self._configuration_fetches if f not in done]
        run = self.settings.run
        configuration: dict[str, object] = dict(run.effective_configuration) or configuration_base()
        for fetch in done:
            assert fetch.values is not None  # step() returned True: the values are in
            add_node_parameters(configuration, fetch.target.rsplit("/", 1)[1], fetch.values)
        run.configuration = yaml.safe_dump(configuration, sort_keys=False)
        nodes = configuration["nodes"]
        assert isinstance(nodes, dict)  # add_node_parameters() filled it
        if not run.parameter_set and "plant" in nodes:
            run.parameter_set = str(nodes["plant"].get("name", ""))
        self.session.write_run()
        self.node.get_logger().info(
            "run configuration: parameters of " + ", ".join(f.target for f in done)
        )

    def _fetch_controller_parameters(self) -> None:
        """Ask the controller node for its kind, gains and map through rclpy's parameter client
        (non-blocking: each discovery tick looks whether the answer is in)."""
        target = self.settings.gains_from
        if not target or self._controller_done:
            return
        if self._controller_fetch is None:
            self._controller_fetch = ControllerParameterFetch(self.node, target)
        values = self._controller_fetch.step()
        if values is None:
            return
        self._controller_done = True
        self._note_controller(target, values)

    def _note_controller(self, source: str, values: dict[str, object]) -> None:
        run = self.settings.run
        kind = str(values.get("controller", "") or "")
        effective = effective_gains(kind, values)
        changed = False
        if not run.controller and kind:
            run.controller, changed = kind, True
        if not run.gains and effective:
            run.gains, changed = effective, True
        if changed:
            self.session.write_run()
            self.node.get_logger().info(
                f"run metadata: controller {run.controller!r}, gains from {source}"
            )

    # -- messages -------------------------------------------------------------
    def _recorder_for(self, topic: RecordedTopic) -> Callable[[bytes], None]:
        record = self._plain_recorder_for(topic)
        if topic.is_parameter_changes:
            changes = self.parameter_changes

            def record_change(data: bytes, record: Callable[[bytes], None] = record) -> None:
                record(data)
                changes.add(data)

            return record_change
        if topic.type_name == PLANT_STATE_TYPE and topic.step and topic.stamp:
            read_stamp, read_step = topic.stamp, topic.step
            note_state = self.parameter_changes.note_state

            def record_state(data: bytes, record: Callable[[bytes], None] = record) -> None:
                record(data)
                # (step, bench time) of the first and newest state: the bench's step grid, to
                # give each announced parameter change the step its stamp stands for.
                note_state((read_step(data), read_stamp(data)))

            return record_state
        return record

    def _plain_recorder_for(self, topic: RecordedTopic) -> Callable[[bytes], None]:
        write = self.writer.write
        counts = self.counts.topic(topic.name)
        read_stamp, read_step, read_run = topic.stamp, topic.step, topic.run
        learns_run = topic.is_plant_state
        clock = time.time_ns
        verdict_topic = self._resolve(topic_names.RUN_VERDICT)

        def record(data: bytes) -> None:
            received = clock()
            bag_id = topic.bag_id
            if bag_id is None:  # first message of an eagerly subscribed topic
                bag_id = self._add_to_bag(topic, self.node.get_publishers_info_by_topic(topic.name))
            foreign = False
            if read_run is not None:
                run = read_run(data)
                if self.run_id is None and learns_run and run:
                    self._learn_run(run)
                foreign = self.run_id is not None and run != self.run_id
            # Counted before it is written: a write that fails (disk full) after the message went
            # into the bag's last chunk must not leave the bag holding more than was received.
            if foreign:
                counts.received += 1
                counts.foreign_run += 1
            else:
                counts.add(read_step(data) if read_step else None)
            write(bag_id, data, received, read_stamp(data) if read_stamp else received)
            if foreign:
                return
            if read_step is not None:
                self.last_progress = time.monotonic()
            if topic.name == verdict_topic:
                self._on_verdict(data)
            if topic.events is not None:
                topic.events(data)
            if topic.done is not None:
                values = topic.done.read(data)
                if values is not None and values[1]:
                    self.done_step = int(values[0])
                    self.done_time = time.monotonic()
                    self.judgement.end_at(self.done_step)  # the run ends there

        return record

    def _learn_run(self, run_id: int) -> None:
        """No run_id parameter: the run is the plant's (its first nonzero run_id)."""
        self.run_id = run_id
        run = self.settings.run
        run.run_id = f"{run_id:016x}"
        self.session.write_run()
        self.node.get_logger().info(f"recording run {run.run_id} (from the plant's state)")

    def _on_verdict(self, data: bytes) -> None:
        """The launcher's verdict: into the bag at once (a recorder killed later keeps it)."""
        try:
            verdict = verdict_from_message(data)
        except (ValueError, KeyError, TypeError) as error:
            self.node.get_logger().error(f"run_verdict message is not a verdict: {error}")
            return
        self.judgement.launcher_verdict = verdict
        self.session.write_verdict(verdict)
        self.node.get_logger().info(f"run verdict from the launcher: {verdict.headline()}")

    @property
    def subscriptions(self) -> list[Subscription]:
        """The subscriptions to wait on (they grow as topics are discovered)."""
        return [t.subscription for t in self.topics.values() if t.subscription is not None]

    def take_messages(self) -> int:
        """Record what has arrived: up to ``take_batch`` messages of each topic in turn."""
        taken = 0
        batch = self.settings.take_batch
        for topic in list(self.topics.values()):
            if topic.subscription is None or topic.record is None:
                continue
            for _ in range(batch):
                data = MessageWaiter.take(topic.subscription)
                if data is None:
                    break
                topic.record(data)
                taken += 1
        return taken

    # -- the loop -----------------------------------------------------------
    def finished(self) -> bool:
        """With stop_on_done: the maneuver's last step is in on every step-numbered topic."""
        if not self.settings.stop_on_done or self.done_step is None:
            return False
        assert self.done_time is not None
        # The grace runs from the last step-numbered message, not from the done sample:
        # a recorder still working through its queue (a loaded machine) is not cut off.
        if time.monotonic() - max(self.done_time, self.last_progress) > self.settings.done_grace:
            return True
        for name, counts in self.counts.topics.items():
            if self.topics[name].step is not None and (counts.last_step or -1) < self.done_step:
                return False
        return True

    def tick(self) -> None:
        """Periodic work between callbacks: discovery and the crash-bounding flush."""
        now = time.monotonic()
        if self.settings.flush_period > 0 and now - self._last_flush >= self.settings.flush_period:
            self.writer.flush()
            self._last_flush = now

    def stop_reason(self, signal_name: str) -> str:
        """What ``closed_by`` says for a stop by signal (:meth:`RunJudgement.stop_reason`)."""
        return self.judgement.stop_reason(signal_name)

    def close(self) -> None:
        """Finish the bag: parameter changes, the verdict it keeps, counts, how it ended."""
        log = self.node.get_logger()
        changes = self.parameter_changes.lines()
        self.writer.set_custom_data(
            "tirebench.parameter_changes", yaml.safe_dump(changes, width=1 << 16)
        )
        for line in changes:
            log.info(f"parameter change recorded: {line}")
        verdict = self.judgement.final(
            self.counts,
            self._resolve(topic_names.PLANT_STATE),
            self.closed_by,
            self.done_step,
            self.writer.failure,
        )
        self.closed_by = self.session.finish(verdict, changes, self.counts, self.closed_by, log)
