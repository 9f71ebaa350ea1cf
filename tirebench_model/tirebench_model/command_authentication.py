"""The run's command key and the authentication code a ``MotorCommand`` carries (issue 29).

Why (docs/threat-model.md): any process on the ROS domain reads every ``PlantState`` and can
publish a ``MotorCommand`` that echoes its ``run_id``, ``step`` and ``sample_token``; rclpy
does not tell a subscriber who published a message.  What such a process does not have is a
secret that only the run's plant and controller hold.  So:

- **The key**: 32 random bytes per run (:func:`new_key`, ``secrets.token_bytes``), made by
  ``tirebench launch`` and handed to the plant (or driver) and the controller off the ROS
  graph — never a parameter, a topic or a service.  A node reads it at start from the file
  named by the environment variable :data:`KEY_FILE_VARIABLE` (:func:`key_from_environment`),
  as :data:`KEY_BYTES` × 2 hex digits.  The launcher sets that variable to ``/dev/stdin`` and
  writes the key into the child's standard input, a pipe only the child holds (it reaches a
  node through ``ros2 run``, ``ip netns exec`` and ``ssh`` alike, and nothing is left on
  disk).  Started by hand, a node may be given a file; a regular file readable by group or
  others is refused (:func:`read_key_file`).
- **The code**: keyed BLAKE2b (``hashlib.blake2b``, personalised :data:`PERSON`), 8 bytes,
  over the command's ``run_id``, ``step``, ``sample_token`` (little-endian u64, u64, u32) and
  the IEEE-754 bits of its ``voltage`` — the ``mac`` field of ``MotorCommand``, the digest read
  as a little-endian u64 (:class:`CommandAuthenticator`).  Checked in constant time
  (``hmac.compare_digest``).  Without the key, a valid code for a new (run, step, token,
  voltage) is a 2⁻⁶⁴ guess per command; a copy of the controller's own command is the
  controller's command (same sample, same voltage), and the plant applies each step's answer
  once (:mod:`tirebench_model.command_admission`).

No key (the variable unset): the node runs unauthenticated — the plant applies commands by
run, step and token only, the controller sends ``mac`` 0 — and both say so on
``/diagnostics`` (``command_authentication: none``); the launcher's verdict then carries the
``unauthenticated_run`` notice.  That is how nodes started by hand (``ros2 run``, the tests'
node launcher) keep working.

ROS-free (stdlib only): the launcher, the nodes and the tests import it alike.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import struct
from collections.abc import Mapping
from pathlib import Path

#: The environment variable naming the file a node reads its run's command key from.
KEY_FILE_VARIABLE = "TIREBENCH_COMMAND_KEY_FILE"
#: What the launcher sets it to: the key comes through the child's standard input (a pipe).
STANDARD_INPUT = "/dev/stdin"
KEY_BYTES = 32
MAC_BYTES = 8
#: BLAKE2b personalisation: a code for a MotorCommand is no code for anything else.
PERSON = b"tirebench-cmd-v1"
#: What ``/diagnostics`` says a node authenticates with (``command_authentication``).
SCHEME = f"blake2b-{MAC_BYTES * 8}"
UNAUTHENTICATED = "none"

_FIELDS = struct.Struct("<QQId")  # run_id, step, sample_token, voltage


class CommandKeyError(ValueError):
    """A command key that cannot be used (the message names the source and why)."""


def new_key() -> bytes:
    """A fresh run's key (:data:`KEY_BYTES` random bytes from the OS's CSPRNG)."""
    return secrets.token_bytes(KEY_BYTES)


def key_text(key: bytes) -> str:
    """The key as a node reads it: hex digits and a newline."""
    return key.hex() + "\n"


def parse_key(text: str, source: str) -> bytes:
    """The key in ``text`` (:data:`KEY_BYTES` × 2 hex digits, surrounding blanks ignored).

    Raises:
        CommandKeyError: anything else, naming ``source``.
    """
    digits = text.strip()
    expected = KEY_BYTES * 2
    if len(digits) != expected:
        raise CommandKeyError(
            f"{KEY_FILE_VARIABLE}: {source} holds {len(digits)} characters, not a command key "
            f"({expected} hex digits; make one with: python3 -c "
            f"'import secrets; print(secrets.token_hex({KEY_BYTES}))')"
        )
    try:
        return bytes.fromhex(digits)
    except ValueError:
        raise CommandKeyError(
            f"{KEY_FILE_VARIABLE}: {source} is not a command key ({expected} hex digits)"
        ) from None


def read_key_file(path: Path) -> bytes:
    """The key in the file ``path`` (a pipe such as ``/dev/stdin``, or a private file).

    Raises:
        CommandKeyError: it cannot be read, is a regular file that group or others may read
            (the key would not be the run's secret), or holds no key.
    """
    try:
        with path.open("rb") as handle:
            mode = os.fstat(handle.fileno()).st_mode
            if stat.S_ISREG(mode) and mode & 0o077:
                raise CommandKeyError(
                    f"{KEY_FILE_VARIABLE}: {path} has mode {stat.S_IMODE(mode):04o}: group and "
                    f"others may read it; allowed: readable by its owner only (chmod 600 {path})"
                )
            data = handle.read(4 * KEY_BYTES)  # more than a key: parse_key names its length
    except OSError as error:
        raise CommandKeyError(f"{KEY_FILE_VARIABLE}: cannot read {path}: {error}") from None
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise CommandKeyError(f"{KEY_FILE_VARIABLE}: {path} is not a command key") from None
    return parse_key(text, str(path))


def key_from_environment(environ: Mapping[str, str] | None = None) -> bytes | None:
    """The run's key from the file :data:`KEY_FILE_VARIABLE` names; None when it is unset.

    Raises:
        CommandKeyError: the variable is set but gives no usable key.
    """
    value = (os.environ if environ is None else environ).get(KEY_FILE_VARIABLE, "")
    if not value:
        return None
    return read_key_file(Path(value))


class CommandAuthenticator:
    """Computes and checks the ``mac`` of a ``MotorCommand`` with one run's key.

    Args:
        key: the run's key (:data:`KEY_BYTES` bytes).
    """

    __slots__ = ("_keyed",)

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_BYTES:
            raise CommandKeyError(f"a command key has {KEY_BYTES} bytes, got {len(key)}")
        # Keyed once; each code copies the keyed state (a copy costs less than keying again).
        self._keyed = hashlib.blake2b(key=key, digest_size=MAC_BYTES, person=PERSON)

    def _digest(self, run_id: int, step: int, sample_token: int, voltage: float) -> bytes:
        state = self._keyed.copy()
        state.update(_FIELDS.pack(run_id, step, sample_token, voltage))
        return state.digest()

    def mac(self, run_id: int, step: int, sample_token: int, voltage: float) -> int:
        """The ``mac`` of a command answering (``run_id``, ``step``, ``sample_token``) with
        ``voltage`` [V]."""
        return int.from_bytes(self._digest(run_id, step, sample_token, voltage), "little")

    def verify(self, run_id: int, step: int, sample_token: int, voltage: float, mac: int) -> bool:
        """Whether ``mac`` is this key's code of the command (constant-time comparison)."""
        if not 0 <= mac < 1 << (8 * MAC_BYTES):
            return False
        return hmac.compare_digest(
            self._digest(run_id, step, sample_token, voltage), mac.to_bytes(MAC_BYTES, "little")
        )
