"""The ROS environment rules: loopback unless asked, and a domain ID per automated run."""

from __future__ import annotations

import pytest

from tirebench_bringup.ros_environment import (
    AUTOMATED_DOMAIN_IDS,
    check_loopback_only,
    claim_domain_id,
    ros_environment,
)


def test_default_environment_is_loopback_only():
    env = ros_environment(60, base={"ROS_LOCALHOST_ONLY": "1", "ROS_STATIC_PEERS": "10.0.0.9"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_STATIC_PEERS"] == "" and "ROS_LOCALHOST_ONLY" not in env
    assert env["ROS_DOMAIN_ID"] == "60"
    check_loopback_only(env)


def test_subnet_only_when_asked_and_refused_by_the_loopback_check():
    env = ros_environment(7, base={}, discovery_range="subnet")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    with pytest.raises(RuntimeError, match="LOCALHOST"):
        check_loopback_only(env)
    with pytest.raises(ValueError, match="discovery range"):
        ros_environment(7, base={}, discovery_range="everywhere")
    with pytest.raises(RuntimeError, match="ROS_STATIC_PEERS"):
        check_loopback_only(
            {
                "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                "ROS_STATIC_PEERS": "192.0.2.1",
                "ROS_DOMAIN_ID": "3",
            }
        )


def test_claimed_domain_ids_are_exclusive():
    first, second = claim_domain_id(), claim_domain_id()
    try:
        assert first.domain_id != second.domain_id
        assert {first.domain_id, second.domain_id} <= set(AUTOMATED_DOMAIN_IDS)
    finally:
        first.release()
        second.release()
