"""The run's command key and a MotorCommand's authentication code (issue 29), without ROS."""

from __future__ import annotations

import hashlib
import hmac
import os
import struct
from pathlib import Path

import pytest

from tirebench_model import command_authentication as auth
from tirebench_model.command_authentication import (
    KEY_FILE_VARIABLE,
    CommandAuthenticator,
    CommandKeyError,
    key_from_environment,
    key_text,
    new_key,
    read_key_file,
)

RUN = 0x1234_5678_9ABC_DEF0


def test_the_code_is_keyed_blake2b_of_run_step_token_and_voltage_bits():
    """An independent derivation (hashlib directly, the field layout of the module docstring)."""
    key = bytes(range(32))
    expected = hashlib.blake2b(
        struct.pack("<QQId", RUN, 7, 0xDEADBEEF, -3.25),
        key=key,
        digest_size=8,
        person=b"tirebench-cmd-v1",
    ).digest()
    mac = CommandAuthenticator(key).mac(RUN, 7, 0xDEADBEEF, -3.25)
    assert mac == int.from_bytes(expected, "little")
    assert CommandAuthenticator(key).verify(RUN, 7, 0xDEADBEEF, -3.25, mac)


def test_any_tampered_field_or_another_key_is_refused():
    key = new_key()
    signer, checker = CommandAuthenticator(key), CommandAuthenticator(key)
    mac = signer.mac(RUN, 41, 99, 12.0)
    assert checker.verify(RUN, 41, 99, 12.0, mac)
    assert not checker.verify(RUN, 41, 99, 12.000000000000002, mac)  # one ulp of voltage
    assert not checker.verify(RUN, 41, 99, -12.0, mac)
    assert not checker.verify(RUN, 42, 99, 12.0, mac)  # step
    assert not checker.verify(RUN, 41, 98, 12.0, mac)  # token
    assert not checker.verify(RUN ^ 1, 41, 99, 12.0, mac)  # run
    assert not checker.verify(RUN, 41, 99, 12.0, mac ^ 1)
    assert not checker.verify(RUN, 41, 99, 12.0, 0)  # no code (a node without the key)
    assert not checker.verify(RUN, 41, 99, 12.0, 2**64)  # not a uint64
    assert not CommandAuthenticator(new_key()).verify(RUN, 41, 99, 12.0, mac)
    # A NaN is authenticated by its bits like any voltage (the safety rules then refuse it).
    nan = float("nan")
    assert checker.verify(RUN, 41, 99, nan, signer.mac(RUN, 41, 99, nan))


def test_the_comparison_is_constant_time(monkeypatch):
    """verify compares digests with hmac.compare_digest, never with ==."""
    calls = []
    compare_digest = hmac.compare_digest

    def spy(a: bytes, b: bytes) -> bool:
        calls.append((a, b))
        return compare_digest(a, b)

    monkeypatch.setattr(auth.hmac, "compare_digest", spy)
    checker = CommandAuthenticator(bytes(32))
    mac = checker.mac(RUN, 1, 2, 3.0)
    assert checker.verify(RUN, 1, 2, 3.0, mac) and not checker.verify(RUN, 1, 2, 3.0, mac ^ 4)
    assert len(calls) == 2 and all(len(a) == len(b) == 8 for a, b in calls)


def test_keys_are_fresh_random_and_read_back_from_their_text(tmp_path: Path):
    keys = {new_key() for _ in range(100)}
    assert len(keys) == 100 and all(len(k) == 32 for k in keys)
    key = new_key()
    path = tmp_path / "run.key"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o600)
    os.write(fd, key_text(key).encode())
    os.close(fd)
    assert read_key_file(path) == key
    assert key_from_environment({KEY_FILE_VARIABLE: str(path)}) == key
    assert key_from_environment({}) is None  # unset: unauthenticated, not an error


def test_a_key_file_others_may_read_or_that_holds_no_key_is_refused(tmp_path: Path):
    path = tmp_path / "run.key"
    path.write_text(key_text(new_key()))
    path.chmod(0o644)
    with pytest.raises(CommandKeyError, match=r"mode 0644.*chmod 600"):
        read_key_file(path)
    path.chmod(0o600)
    read_key_file(path)
    for text in ("", "abc", "zz" * 32, key_text(new_key()) * 2):
        path.write_text(text)
        with pytest.raises(CommandKeyError, match=KEY_FILE_VARIABLE):
            read_key_file(path)
    with pytest.raises(CommandKeyError, match="cannot read"):
        key_from_environment({KEY_FILE_VARIABLE: str(tmp_path / "missing")})


def test_a_pipe_carries_the_key_as_the_launcher_hands_it_over():
    key = new_key()
    read_end, write_end = os.pipe()
    os.write(write_end, key_text(key).encode())
    os.close(write_end)
    try:
        assert read_key_file(Path(f"/dev/fd/{read_end}")) == key  # a pipe: no mode check
    finally:
        os.close(read_end)
