"""The type of a YAML mapping as ``yaml.safe_load`` returns it.

types-PyYAML leaves the result of ``yaml.safe_load`` untyped (a document can hold any nesting of
mappings, sequences and scalars), and the readers here index into it several levels deep
(``document["starting_time"]["nanoseconds_since_epoch"]``), converting each field as they read it
(``int()``, ``str()``, :func:`.qos.parse_qos_profiles`). A recursive union would turn every such
read into a chain of ``isinstance`` checks that the conversions already make, so the library's
YAML documents keep the loader's untyped values, named once here.
"""

from __future__ import annotations

from typing import Any

YamlMapping = dict[str, Any]  # Any: what yaml.safe_load gives (types-PyYAML); see above
